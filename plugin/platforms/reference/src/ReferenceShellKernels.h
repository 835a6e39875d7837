#ifndef OMM_CORESHELL_REFERENCESHELLKERNELS_H_
#define OMM_CORESHELL_REFERENCESHELLKERNELS_H_

// The kernels of the Reference and CPU platforms (the CPU platform derives from the Reference
// platform and shares its position, velocity and force arrays, ReferencePlatform::PlatformData).
// The work is split over a SpinPool of the CPU platform's "Threads" (ShellForce::setNumThreads()
// threads on Reference, 1 by default); for a given thread count the results are bitwise reproducible
// (fixed partition, fixed order of the sums).

#include "ShellKernels.h"
#include "SpinPool.h"
#include "openmm/Vec3.h"
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace OmmCoreShell {

class ReferenceCalcShellForceKernel : public CalcShellForceKernel {
public:
    ReferenceCalcShellForceKernel(std::string name, const OpenMM::Platform& platform)
        : CalcShellForceKernel(name, platform) {}
    void initialize(const OpenMM::System& system, const ShellForce& force) override;
    double execute(OpenMM::ContextImpl& context, bool includeForces, bool includeEnergy) override;
    void copyParametersToContext(OpenMM::ContextImpl& context, const ShellForce& force) override;

private:
    void copyRestValues();
    void setUpThreads(OpenMM::ContextImpl& context);
    // The energy of every term, their forces stored into f (store) or added to it.
    double compute(OpenMM::ContextImpl& context, const OpenMM::Vec3* x, OpenMM::Vec3* f, bool store);
    // Adds the forces of terms [begin, end) into f; returns their energy.
    double evaluate(const OpenMM::Vec3* x, OpenMM::Vec3* f, int begin, int end, const double* p) const;

    // wca: a Verlet list over the force's particles (ReferenceShellWca.cpp).
    void setUpWca();
    double computeWca(OpenMM::ContextImpl& context, const OpenMM::Vec3* x, OpenMM::Vec3* f, bool store);
    bool wcaListStale(const OpenMM::Vec3* x, int begin, int end) const;
    void buildWcaList(const OpenMM::Vec3* x);
    double wcaRange(const OpenMM::Vec3* x, OpenMM::Vec3* f, int begin, int end, double eps, bool store) const;

    const ShellForce* owner = nullptr;  // in the Context's System, which outlives the kernel
    int kind = 0, plasticity = 0, per = 1, numParticles = 0;
    std::vector<int> atoms;          // per particles per term, contiguous
    std::vector<double> rest;        // r0 or theta0
    std::vector<double> cos0, sin0;  // of each theta0 (bend)
    std::vector<std::string> names;  // global parameters read at each evaluation
    // Threads: term chunk [termBegin[t], termBegin[t+1]) adds into buffer t over particles [lo[t], hi[t]];
    // particle chunk [partBegin[t], partBegin[t+1]) is reduced by thread t.
    int threads = 0;
    std::vector<OpenMM::Vec3> scratch;  // forces of an energy-only evaluation
    std::shared_ptr<SpinPool> pool;     // the Context's, with threads > 1
    std::vector<int> termBegin, partBegin, lo, hi;
    std::vector<std::vector<OpenMM::Vec3>> buffers;
    std::vector<double> threadEnergy;
    std::vector<char> threadStale;
    // wca
    std::vector<int> exclStart, excl;  // per particle (CSR), sorted
    std::vector<double> sigmaOf;       // per particle
    std::vector<int> nbStart, nb;      // the Verlet list of each term's particle (both directions)
    std::vector<OpenMM::Vec3> xBuilt;  // each term's particle at the last build
    bool listBuilt = false;
    double skin = 0;
};

/** LangevinMiddleIntegrator's step with ShellIntegrator's counter-based noise, one threaded pass over
 *  the particles.  What a step does to one particle is the loop body of execute()
 *  (ReferenceShellIntegrator.cpp): a new term of the equations of motion goes there. */
class ReferenceIntegrateShellStepKernel : public IntegrateShellStepKernel {
public:
    ReferenceIntegrateShellStepKernel(std::string name, const OpenMM::Platform& platform)
        : IntegrateShellStepKernel(name, platform) {}
    void initialize(const OpenMM::System& system, const ShellIntegrator& integrator) override;
    void execute(OpenMM::ContextImpl& context, const ShellIntegrator& integrator) override;
    double computeKineticEnergy(OpenMM::ContextImpl& context, const ShellIntegrator& integrator) override;

private:
    std::vector<double> inverseMass;
    std::vector<double> noiseFactor;  // sqrt(kT / m) per particle, for the cached temperature
    double cachedTemperature = -1;
    std::shared_ptr<SpinPool> pool;  // the Context's (CPU platform, threads > 1)
    bool poolChosen = false;
};

} // namespace OmmCoreShell

#endif
