// The IntegrateShellStepKernel of the Reference and CPU platforms.
#include "ReferenceShellKernels.h"
#include "internal/ShellNoise.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/reference/ReferencePlatform.h"
#include "openmm/reference/SimTKOpenMMRealType.h"
#include <cmath>
#include <string>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

void ReferenceIntegrateShellStepKernel::initialize(const System& system, const ShellIntegrator& integrator) {
    inverseMass.resize(system.getNumParticles());
    for (int i = 0; i < system.getNumParticles(); i++) {
        double m = system.getParticleMass(i);
        inverseMass[i] = m == 0 ? 0 : 1 / m;
    }
    cachedTemperature = -1;
    pool.reset();
    poolChosen = false;
}

void ReferenceIntegrateShellStepKernel::execute(ContextImpl& context, const ShellIntegrator& integrator) {
    if (!poolChosen) {
        // The CPU platform's thread count ("Threads"); the Reference platform runs on one thread.
        int threads = 1;
        if (context.getPlatform().getName() == "CPU")
            threads = std::stoi(context.getPlatform().getPropertyValue(context.getOwner(), "Threads"));
        if (threads > 1 && (int) inverseMass.size() >= integrator.getParallelThreshold())
            pool = SpinPool::of(&context, threads);
        poolChosen = true;
    }
    auto* data = reinterpret_cast<ReferencePlatform::PlatformData*>(context.getPlatformData());
    Vec3* x = data->positions->data();
    Vec3* v = data->velocities->data();
    const Vec3* f = data->forces->data();
    const int n = (int) inverseMass.size();
    const double temperature = integrator.getTemperature();
    if (temperature != cachedTemperature) {
        noiseFactor.resize(n);
        for (int i = 0; i < n; i++)
            noiseFactor[i] = sqrt(BOLTZ * temperature * inverseMass[i]);
        cachedTemperature = temperature;
    }
    // One particle's step of LangevinMiddleIntegrator's scheme (see ShellIntegrator.h): the same
    // arithmetic, in the same order, as its Reference and CPU kernels.  A new term of the equations
    // of motion goes into this loop, its parameters read from the integrator above it.  (Kept as
    // locals and one lambda: a struct of the parameters and a helper function made the compiler
    // reload them per particle, 17% more instructions in this loop, measured with callgrind.)
    const double dt = integrator.getStepSize(), halfdt = 0.5 * dt;
    const double vscale = exp(-dt * integrator.getFriction()), noisescale = sqrt(1 - vscale * vscale);
    const long long stepIndex = data->stepCount;
    const uint64_t key = integrator.getNoiseKey();
    const double* im = inverseMass.data();
    const double* nf = noiseFactor.data();
    const noise::Ziggurat& zig = noise::ziggurat();
    auto run = [&](int begin, int end) {
        for (int i = begin; i < end; i++) {
            if (im[i] == 0.0)
                continue;
            const Vec3 r = noise::particleNormals(zig, key, stepIndex, i);
            Vec3 vi = v[i] + (dt * im[i]) * f[i];
            Vec3 xp = x[i] + vi * halfdt;
            vi = vscale * vi + (noisescale * nf[i]) * r;
            xp = xp + vi * halfdt;
            v[i] = vi;
            x[i] = xp;
        }
    };
    const int threads = pool ? pool->getNumThreads() : 1;
    if (threads == 1)
        run(0, n);
    else
        pool->run([&](int t) { run((int) ((long long) n * t / threads), (int) ((long long) n * (t + 1) / threads)); });
    data->time += dt;
    data->stepCount++;
}

double ReferenceIntegrateShellStepKernel::computeKineticEnergy(ContextImpl& context, const ShellIntegrator& integrator) {
    auto* data = reinterpret_cast<ReferencePlatform::PlatformData*>(context.getPlatformData());
    const vector<Vec3>& v = *data->velocities;
    double energy = 0;
    for (size_t i = 0; i < inverseMass.size(); i++)
        if (inverseMass[i] != 0)
            energy += v[i].dot(v[i]) / inverseMass[i];
    return 0.5 * energy;
}

} // namespace OmmCoreShell
