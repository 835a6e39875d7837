#ifndef OMM_CORESHELL_SHELLFORCEIMPL_H_
#define OMM_CORESHELL_SHELLFORCEIMPL_H_

// The ForceImpl of a ShellForce: hands the work to the platform's CalcShellForceKernel.

#include "ShellForce.h"
#include "openmm/Kernel.h"
#include "openmm/internal/ForceImpl.h"
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace OmmCoreShell {

class ShellForceImpl : public OpenMM::ForceImpl {
public:
    explicit ShellForceImpl(const ShellForce& owner) : owner(owner) {}
    void initialize(OpenMM::ContextImpl& context) override;
    const ShellForce& getOwner() const override { return owner; }
    double calcForcesAndEnergy(OpenMM::ContextImpl& context, bool includeForces, bool includeEnergy,
                               int groups) override;
    std::map<std::string, double> getDefaultParameters() override;
    std::vector<std::string> getKernelNames() override;
    std::vector<std::pair<int, int>> getBondedParticles() const override;
    void updateParametersInContext(OpenMM::ContextImpl& context);

private:
    const ShellForce& owner;
    OpenMM::Kernel kernel;
};

} // namespace OmmCoreShell

#endif
