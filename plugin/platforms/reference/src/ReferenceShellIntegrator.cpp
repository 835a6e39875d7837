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

namespace {

// What one step needs besides the particle arrays, fixed for the step.
struct StepParameters {
    double dt, halfdt;
    double vscale, noisescale;  // a = exp(-friction dt) and sqrt(1 - a^2)
    long long step;             // the Context's step count: keys the noise
    uint64_t key;
    const noise::Ziggurat* zig;
};

// One particle's step of LangevinMiddleIntegrator's scheme (see ShellIntegrator.h): the same
// arithmetic, in the same order, as its Reference and CPU kernels.
inline void stepParticle(const StepParameters& s, int i, double im, double nf, Vec3& x, Vec3& v, const Vec3& f) {
    const Vec3 r = noise::particleNormals(*s.zig, s.key, s.step, i);
    Vec3 vi = v + (s.dt * im) * f;
    Vec3 xp = x + vi * s.halfdt;
    vi = s.vscale * vi + (s.noisescale * nf) * r;
    xp = xp + vi * s.halfdt;
    v = vi;
    x = xp;
}

} // namespace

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
    StepParameters s;
    s.dt = integrator.getStepSize();
    s.halfdt = 0.5 * s.dt;
    s.vscale = exp(-s.dt * integrator.getFriction());
    s.noisescale = sqrt(1 - s.vscale * s.vscale);
    s.step = data->stepCount;
    s.key = integrator.getNoiseKey();
    s.zig = &noise::ziggurat();
    const double* im = inverseMass.data();
    const double* nf = noiseFactor.data();
    auto run = [&](int begin, int end) {
        for (int i = begin; i < end; i++)
            if (im[i] != 0.0)
                stepParticle(s, i, im[i], nf[i], x[i], v[i], f[i]);
    };
    const int threads = pool ? pool->getNumThreads() : 1;
    if (threads == 1)
        run(0, n);
    else
        pool->run([&](int t) { run((int) ((long long) n * t / threads), (int) ((long long) n * (t + 1) / threads)); });
    data->time += s.dt;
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
