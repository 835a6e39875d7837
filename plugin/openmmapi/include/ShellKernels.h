#ifndef OMM_CORESHELL_SHELLKERNELS_H_
#define OMM_CORESHELL_SHELLKERNELS_H_

// The kernels of the plugin: what a platform implements to run a ShellForce and a ShellIntegrator.
//
// A platform's library registers a KernelFactory for these names in its registerKernelFactories()
// (platforms/reference does so for the Reference platform and the CPU platform, which derives from
// it).  A Context on a platform that has no factory for them is refused by OpenMM ("does not support
// all required kernels"); a common-compute (CUDA, OpenCL, HIP) implementation is a new folder
// platforms/common with its factory, and nothing here changes.

#include "ShellForce.h"
#include "ShellIntegrator.h"
#include "openmm/KernelImpl.h"
#include "openmm/Platform.h"
#include "openmm/System.h"
#include <string>

namespace OmmCoreShell {

/** Computes the energy and forces of one ShellForce. */
class CalcShellForceKernel : public OpenMM::KernelImpl {
public:
    static std::string Name() { return "CalcShellForce"; }
    CalcShellForceKernel(std::string name, const OpenMM::Platform& platform) : OpenMM::KernelImpl(name, platform) {}
    /** Called once, when the Context is created: check the force against the System and copy its terms. */
    virtual void initialize(const OpenMM::System& system, const ShellForce& force) = 0;
    /** Add the force's forces (includeForces) into the Context's and return its energy. */
    virtual double execute(OpenMM::ContextImpl& context, bool includeForces, bool includeEnergy) = 0;
    /** Copy the force's rest values into the kernel (its particles must not have changed). */
    virtual void copyParametersToContext(OpenMM::ContextImpl& context, const ShellForce& force) = 0;
};

/** Advances a Context by one step of a ShellIntegrator (the forces are computed before each call). */
class IntegrateShellStepKernel : public OpenMM::KernelImpl {
public:
    static std::string Name() { return "IntegrateShellStep"; }
    IntegrateShellStepKernel(std::string name, const OpenMM::Platform& platform) : OpenMM::KernelImpl(name, platform) {}
    /** Called once, when the integrator is bound to a Context. */
    virtual void initialize(const OpenMM::System& system, const ShellIntegrator& integrator) = 0;
    /** One step from the Context's positions, velocities and forces; the time and step count advance. */
    virtual void execute(OpenMM::ContextImpl& context, const ShellIntegrator& integrator) = 0;
    /** The kinetic energy of the Context's velocities. */
    virtual double computeKineticEnergy(OpenMM::ContextImpl& context, const ShellIntegrator& integrator) = 0;
};

} // namespace OmmCoreShell

#endif
