#ifndef OMM_CORESHELL_SHELLINTEGRATORPROXY_H_
#define OMM_CORESHELL_SHELLINTEGRATORPROXY_H_

#include "openmm/serialization/SerializationProxy.h"

namespace OmmCoreShell {

/** The XML of a ShellIntegrator (type "OmmCoreShellIntegrator"). */
class ShellIntegratorProxy : public OpenMM::SerializationProxy {
public:
    ShellIntegratorProxy();
    void serialize(const void* object, OpenMM::SerializationNode& node) const override;
    void* deserialize(const OpenMM::SerializationNode& node) const override;
};

} // namespace OmmCoreShell

#endif
