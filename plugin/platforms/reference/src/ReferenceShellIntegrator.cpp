// The IntegrateShellStepKernel of the Reference and CPU platforms.
#include "ReferenceShellKernels.h"
#include "internal/ShellNoise.h"
#include "openmm/OpenMMException.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/reference/ReferencePlatform.h"
#include "openmm/reference/SimTKOpenMMRealType.h"
#include <cmath>
#include <string>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

namespace {

// The contacts' geometry for friction, read from the Context's parameters once per step.
struct FrictionParameters {
    double muCore = 0, muWall = 0;
    double coreRadius = 0, coreEps = 0, coreSigma = 0, coreRange = 0, coreReach2 = 0;
    double wallFixedZ = 0, wallMovingZ = 0, wallEps = 0, wallSigma = 0, wallRange = 0;
};

const double WCA_RANGE = std::pow(2.0, 1.0 / 6.0);  // as ReferenceShellKernels.cpp

// The WCA's repulsion -dE/dd at d (the normal force of a contact), the core force's arithmetic.
inline double wcaPush(double d, double eps, double sigma) {
    const double inv = sigma / d, s2 = inv * inv, s6 = s2 * s2 * s2;
    return 24.0 * eps * s6 * (2.0 * s6 - 1.0) / d;
}

// The impulse-limited Coulomb step on the tangential velocity vt: cancel it if dvMax (mu N dt / m)
// can, else shorten it by dvMax.  Returns the velocity change.
inline Vec3 coulomb(const Vec3& vt, double dvMax) {
    const double t2 = vt.dot(vt);
    if (t2 <= dvMax * dvMax)
        return -vt;
    return vt * (-dvMax / std::sqrt(t2));
}

// Friction on the kicked velocity vi of a particle at x (where the forces were computed): returns
// the velocity change dv (the friction force is dv m / dt); the core's z force into forceZ.
inline Vec3 applyFriction(const FrictionParameters& fp, double dt, double im, const Vec3& x, Vec3& vi,
                          double& forceZ) {
    Vec3 dv;
    double fz = 0;
    if (fp.muCore > 0) {
        const double rho2 = x[0] * x[0] + x[1] * x[1];
        if (rho2 <= fp.coreReach2) {
            const double rho = std::sqrt(rho2), d = rho - fp.coreRadius;
            if (d <= fp.coreRange) {
                const double n = wcaPush(d, fp.coreEps, fp.coreSigma);
                if (n > 0) {
                    const Vec3 u(x[0] / rho, x[1] / rho, 0.0);
                    const Vec3 vt = vi - u * vi.dot(u);
                    dv = coulomb(vt, fp.muCore * n * dt * im);
                    vi += dv;
                    fz = dv[2] / (im * dt);
                }
            }
        }
    }
    if (fp.muWall > 0) {
        const double ds[2] = {x[2] - fp.wallFixedZ, fp.wallMovingZ - x[2]};
        for (double d : ds)
            if (d <= fp.wallRange) {
                const double n = wcaPush(d, fp.wallEps, fp.wallSigma);
                if (n > 0) {
                    const Vec3 dw = coulomb(Vec3(vi[0], vi[1], 0.0), fp.muWall * n * dt * im);
                    vi += dw;
                    dv += dw;
                }
            }
    }
    forceZ = fz;
    return dv;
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
    frictionWork.clear();
    frictionForceZ.clear();
    workOffset = forceZOffset = 0;
}

void ReferenceIntegrateShellStepKernel::allocateFriction() {
    if (frictionWork.empty()) {
        frictionWork.assign(inverseMass.size(), 0.0);
        frictionForceZ.assign(inverseMass.size(), 0.0);
    }
}

// A global parameter of the contact forces that friction needs, with an error naming it.
static double contactParameter(ContextImpl& context, const string& name, const char* what) {
    const auto& p = context.getParameters();
    auto it = p.find(name);
    if (it == p.end())
        throw OpenMMException(string("ShellIntegrator: ") + what + " friction needs the Context parameter '" + name +
                              "' (a ShellForce '" + (string(what) == "core" ? "core" : "wall_fixed/wall_moving") +
                              "' or the Custom force of the same parameters); the System has none");
    return it->second;
}

static FrictionParameters frictionParameters(ContextImpl& context, const ShellIntegrator& integrator) {
    FrictionParameters fp;
    fp.muCore = integrator.getCoreFriction();
    fp.muWall = integrator.getWallFriction();
    if (fp.muCore > 0) {
        fp.coreRadius = contactParameter(context, "core_radius", "core");
        fp.coreEps = contactParameter(context, "core_eps", "core");
        fp.coreSigma = contactParameter(context, "core_sigma", "core");
        fp.coreRange = WCA_RANGE * fp.coreSigma;
        const double reach = fp.coreRadius + fp.coreRange;
        fp.coreReach2 = reach * reach;
    }
    if (fp.muWall > 0) {
        // a wall the System does not have (a release removes the moving one) stays out of reach
        const auto& p = context.getParameters();
        if (p.count("wall_fixed_z") == 0 && p.count("wall_moving_z") == 0)
            contactParameter(context, "wall_fixed_z", "wall");  // throws, naming it
        fp.wallFixedZ = p.count("wall_fixed_z") ? p.at("wall_fixed_z") : -INFINITY;
        fp.wallMovingZ = p.count("wall_moving_z") ? p.at("wall_moving_z") : INFINITY;
        fp.wallEps = contactParameter(context, "wall_eps", "wall");
        fp.wallSigma = contactParameter(context, "wall_sigma", "wall");
        fp.wallRange = WCA_RANGE * fp.wallSigma;
    }
    return fp;
}

double ReferenceIntegrateShellStepKernel::getFrictionWork() const {
    double w = workOffset;
    for (double x : frictionWork)
        w += x;
    return w;
}

double ReferenceIntegrateShellStepKernel::getCoreFrictionForceZ() const {
    double f = forceZOffset;
    for (double x : frictionForceZ)
        f += x;
    return f;
}

vector<double> ReferenceIntegrateShellStepKernel::getFrictionState() const {
    if (frictionWork.empty())
        return {};
    vector<double> state = {workOffset, forceZOffset};
    state.insert(state.end(), frictionWork.begin(), frictionWork.end());
    state.insert(state.end(), frictionForceZ.begin(), frictionForceZ.end());
    return state;
}

void ReferenceIntegrateShellStepKernel::setFrictionState(const vector<double>& state) {
    const size_t n = inverseMass.size();
    if (state.empty()) {
        frictionWork.clear();
        frictionForceZ.clear();
        workOffset = forceZOffset = 0;
        return;
    }
    if (state.size() != 2 + 2 * n)
        throw OpenMMException("loadCheckpoint: the ShellIntegrator's friction state is for " +
                              to_string((state.size() - 2) / 2) + " particles, the System has " + to_string(n));
    workOffset = state[0];
    forceZOffset = state[1];
    frictionWork.assign(state.begin() + 2, state.begin() + 2 + n);
    frictionForceZ.assign(state.begin() + 2 + n, state.end());
}

void ReferenceIntegrateShellStepKernel::setFrictionTotals(double work, double coreForceZ) {
    frictionWork.assign(inverseMass.size(), 0.0);
    frictionForceZ.assign(inverseMass.size(), 0.0);
    workOffset = work;
    forceZOffset = coreForceZ;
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
    // Coulomb friction (ShellIntegrator.h): the same step with the Coulomb step after the kick, in a
    // loop of its own, so that the frictionless one above is untouched.
    const bool friction = integrator.getCoreFriction() > 0 || integrator.getWallFriction() > 0;
    FrictionParameters fp;
    double *work = nullptr, *forceZ = nullptr;
    if (friction) {
        fp = frictionParameters(context, integrator);
        allocateFriction();
        forceZOffset = 0;  // the last step's force is this step's
        work = frictionWork.data();
        forceZ = frictionForceZ.data();
    } else if (!frictionForceZ.empty()) {
        std::fill(frictionForceZ.begin(), frictionForceZ.end(), 0.0);  // friction switched off
        forceZOffset = 0;
    }
    auto runFriction = [&](int begin, int end) {
        for (int i = begin; i < end; i++) {
            if (im[i] == 0.0)
                continue;
            const Vec3 r = noise::particleNormals(zig, key, stepIndex, i);
            Vec3 vi = v[i] + (dt * im[i]) * f[i];
            const Vec3 dv = applyFriction(fp, dt, im[i], x[i], vi, forceZ[i]);
            Vec3 xp = x[i] + vi * halfdt;
            vi = vscale * vi + (noisescale * nf[i]) * r;
            xp = xp + vi * halfdt;
            // the work the friction force dv m / dt did on the step's displacement, negated
            work[i] -= dv.dot(xp - x[i]) / (im[i] * dt);
            v[i] = vi;
            x[i] = xp;
        }
    };
    auto run = [&](int begin, int end) {
        if (friction) {
            runFriction(begin, end);
            return;
        }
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
