#ifndef OMM_CORESHELL_REFERENCESHELLKERNELFACTORY_H_
#define OMM_CORESHELL_REFERENCESHELLKERNELFACTORY_H_

#include "openmm/KernelFactory.h"

namespace OmmCoreShell {

/** Creates the plugin's kernels for the Reference platform and the CPU platform (which derives from
 *  it and shares its data). */
class ReferenceShellKernelFactory : public OpenMM::KernelFactory {
public:
    OpenMM::KernelImpl* createKernelImpl(std::string name, const OpenMM::Platform& platform,
                                         OpenMM::ContextImpl& context) const override;
};

} // namespace OmmCoreShell

// Registers the factory with every platform that is a ReferencePlatform (Reference and CPU).  OpenMM
// calls registerKernelFactories() for each library of its plugins directory (loadPluginsFromDirectory,
// done by `import openmm`) or for one library loaded with Platform::loadPluginLibrary; the second name
// is for programs that link this library (the tests), where the first is ambiguous.
extern "C" __attribute__((visibility("default"))) void registerPlatforms();
extern "C" __attribute__((visibility("default"))) void registerKernelFactories();
extern "C" __attribute__((visibility("default"))) void registerOmmCoreShellReferenceKernelFactories();

#endif
