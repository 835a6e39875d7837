#include "ReferenceShellKernelFactory.h"
#include "ReferenceShellKernels.h"
#include "internal/ShellVersion.h"
#include "openmm/OpenMMException.h"
#include "openmm/reference/ReferencePlatform.h"

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

KernelImpl* ReferenceShellKernelFactory::createKernelImpl(string name, const Platform& platform,
                                                          ContextImpl& context) const {
    if (name == CalcShellForceKernel::Name())
        return new ReferenceCalcShellForceKernel(name, platform);
    if (name == IntegrateShellStepKernel::Name())
        return new ReferenceIntegrateShellStepKernel(name, platform);
    throw OpenMMException("ReferenceShellKernelFactory: no kernel '" + name + "'");
}

} // namespace OmmCoreShell

extern "C" void registerPlatforms() {}

extern "C" void registerKernelFactories() {
    if (!OmmCoreShell::builtForThisOpenMM())  // internal/ShellVersion.h
        return;
    for (int i = 0; i < Platform::getNumPlatforms(); i++) {
        Platform& platform = Platform::getPlatform(i);
        if (dynamic_cast<ReferencePlatform*>(&platform) == nullptr)
            continue;
        // One factory per platform: a Platform deletes its factories when it is destroyed.
        auto* factory = new OmmCoreShell::ReferenceShellKernelFactory();
        platform.registerKernelFactory(OmmCoreShell::CalcShellForceKernel::Name(), factory);
        platform.registerKernelFactory(OmmCoreShell::IntegrateShellStepKernel::Name(), factory);
    }
}

extern "C" void registerOmmCoreShellReferenceKernelFactories() { registerKernelFactories(); }
