#ifndef OMM_CORESHELL_SHELLFORCEPROXY_H_
#define OMM_CORESHELL_SHELLFORCEPROXY_H_

#include "openmm/serialization/SerializationProxy.h"

namespace OmmCoreShell {

/** The XML of a ShellForce (type "OmmCoreShellForce"). */
class ShellForceProxy : public OpenMM::SerializationProxy {
public:
    ShellForceProxy();
    void serialize(const void* object, OpenMM::SerializationNode& node) const override;
    void* deserialize(const OpenMM::SerializationNode& node) const override;
};

} // namespace OmmCoreShell

#endif
