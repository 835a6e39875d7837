#ifndef OMM_CORESHELL_SHELLINTEGRATOR_H_
#define OMM_CORESHELL_SHELLINTEGRATOR_H_

// Langevin dynamics: the scheme of OpenMM's LangevinMiddleIntegrator, compiled into one pass over
// the particles, with noise that depends only on (seed, step, particle).  The step is the platform's
// IntegrateShellStepKernel (ShellKernels.h); platforms/reference implements it for the Reference and
// CPU platforms (on the CPU platform's thread count), and a Context on any other platform is refused.
//
// Each step, for every particle of nonzero mass (forces f at positions x):
//   v += dt f / m
//   x' = x + v dt/2
//   v  = a v + sqrt((1 - a^2) kT / m) R,     a = exp(-friction dt), R three standard normals
//   x  = x' + v dt/2
// the same arithmetic as LangevinMiddleIntegrator's Reference and CPU kernels (at temperature 0 the
// two give the same trajectory, to the last bit on the same platform).
//
// Why it exists: OpenMM's CPU kernel for LangevinMiddleIntegrator draws its normals through
// CpuRandom, whose per-thread "next Gaussian" slots are adjacent in one array, so two threads write
// the same cache line for every number drawn; on two threads the integrator alone runs at half its
// one-thread speed.  Here each particle's normals come from a counter-based generator (SplitMix64
// over a hash of the seed, the Context's step count and the particle index, turned into normals by
// a 128-layer ziggurat): nothing is shared between threads, the noise is the same for any thread
// count, and a Context restored from a State (step count included) draws the same noise as one
// that never stopped.  The generator is internal/ShellNoise.h, shared by every kernel.
//
// No constraints and no virtual sites (the shell has neither): initialize() refuses a System with
// either.  Temperature in kelvin, friction in 1/ps, step in ps, as OpenMM's integrators.  XML: the
// serialization proxy "OmmCoreShellIntegrator" (serialization/).

#include "openmm/Integrator.h"
#include "openmm/Kernel.h"
#include <cstdint>
#include <string>
#include <vector>

namespace OpenMM {
class ContextImpl;
}

namespace OmmCoreShell {

class ShellIntegrator : public OpenMM::Integrator {
public:
    ShellIntegrator(double temperature, double frictionCoeff, double stepSize);

    double getTemperature() const { return temperature; }
    void setTemperature(double temp);
    double getFriction() const { return friction; }
    void setFriction(double coeff);
    /** The seed of the noise; 0 (the default) picks a new one when the integrator is bound to a
     *  Context. */
    int getRandomNumberSeed() const { return seed; }
    void setRandomNumberSeed(int s) { seed = s; }
    /** Below this many particles a step runs on the calling thread (default 4096). */
    int getParallelThreshold() const { return parallelThreshold; }
    void setParallelThreshold(int n);

    void step(int steps) override;

    /** The three standard normals a particle draws at a step (for tests of the generator). */
    static void normals(uint64_t key, long long step, int particle, double out[3]);
    /** The generator key of a seed. */
    static uint64_t keyOf(int seed);
    /** The generator key in use: keyOf(the seed, or the one picked for seed 0), set when the
     *  integrator is bound to a Context (or restored from a checkpoint). */
    uint64_t getNoiseKey() const { return key; }

protected:
    void initialize(OpenMM::ContextImpl& context) override;
    void cleanup() override;
    std::vector<std::string> getKernelNames() override;
    double computeKineticEnergy() override;
    bool kineticEnergyRequiresForce() const override { return false; }
    double getVelocityTimeOffset() const override { return getStepSize() / 2; }
    void createCheckpoint(std::ostream& stream) const override;
    void loadCheckpoint(std::istream& stream) override;

private:
    double temperature, friction;
    int seed, parallelThreshold;
    uint64_t key = 0;
    OpenMM::Kernel kernel;
};

} // namespace OmmCoreShell

#endif
