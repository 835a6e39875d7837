#include "ShellIntegrator.h"
#include "openmm/Context.h"
#include "openmm/OpenMMException.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include "SpinPool.h"
#include <string>
#include "openmm/reference/ReferencePlatform.h"
#include "openmm/reference/SimTKOpenMMRealType.h"
#include <algorithm>
#include <cmath>
#include <istream>
#include <ostream>
#include <random>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

// ---------------------------------------------------------------------------------------------
// The noise: SplitMix64 streams keyed by (seed, step, particle), normals by a 128-layer ziggurat
// (Marsaglia & Tsang 2000, with the layer and the abscissa taken from different bits of each draw).

static const uint64_t GOLDEN = 0x9E3779B97F4A7C15ULL;

static inline uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

namespace {

struct Stream {
    uint64_t s;
    uint64_t next() { return mix64(s += GOLDEN); }
    // Uniform on (0, 1].
    double uniform() { return ((next() >> 11) + 1) * 0x1p-53; }
};

// Layer i (0 <= i < 128) has right edge X[i]; layers 1..127 span heights F[i]..F[i+1] with
// F[i] = exp(-X[i]^2/2), layer 0 is the base strip of height F[1] plus the tail beyond X[1] = R.
// Every layer has area V.
struct Ziggurat {
    static constexpr double R = 3.442619855899;
    static constexpr double V = 9.91256303526217e-3;
    double X[129], F[129];
    Ziggurat() {
        auto f = [](double x) { return exp(-0.5 * x * x); };
        X[0] = V / f(R);
        X[1] = R;
        for (int i = 1; i < 127; i++)
            X[i + 1] = sqrt(-2 * log(V / X[i] + f(X[i])));
        X[128] = 0;
        F[0] = f(R);
        for (int i = 1; i < 128; i++)
            F[i] = f(X[i]);
        F[128] = 1;
    }
    double normal(Stream& st) const {
        for (;;) {
            const uint64_t b = st.next();
            const int i = (int) (b & 127);
            const double u = (double) ((int64_t) b >> 11) * 0x1p-52;  // [-1, 1)
            const double z = u * X[i];
            if (fabs(z) < X[i + 1])
                return z;
            if (i == 0) {  // the tail beyond R
                double a, c;
                do {
                    a = -log(st.uniform()) / R;
                    c = -log(st.uniform());
                } while (c + c < a * a);
                return u < 0 ? -(R + a) : R + a;
            }
            if (F[i] + st.uniform() * (F[i + 1] - F[i]) < exp(-0.5 * z * z))
                return z;
        }
    }
};

const Ziggurat& ziggurat() {
    static const Ziggurat table;
    return table;
}

inline Stream streamOf(uint64_t key, long long step, int particle) {
    return Stream{mix64(mix64(key ^ (uint64_t) step) + (uint64_t) particle * GOLDEN)};
}

} // namespace

uint64_t ShellIntegrator::keyOf(int s) { return mix64((uint64_t) (uint32_t) s + 0x5DEECE66DULL); }

// The three normals of a bead at a step: the one definition that the step and the tests share.
static inline Vec3 beadNormals(const Ziggurat& z, uint64_t key, long long step, int particle) {
    Stream st = streamOf(key, step, particle);
    const double r0 = z.normal(st), r1 = z.normal(st), r2 = z.normal(st);
    return Vec3(r0, r1, r2);
}

void ShellIntegrator::normals(uint64_t key, long long step, int particle, double out[3]) {
    const Vec3 r = beadNormals(ziggurat(), key, step, particle);
    for (int k = 0; k < 3; k++)
        out[k] = r[k];
}

// ---------------------------------------------------------------------------------------------
// ShellIntegrator

ShellIntegrator::ShellIntegrator(double temperature, double frictionCoeff, double stepSize)
    : seed(0), parallelThreshold(4096) {
    setTemperature(temperature);
    setFriction(frictionCoeff);
    setStepSize(stepSize);
    setConstraintTolerance(1e-5);
}

void ShellIntegrator::setTemperature(double temp) {
    if (temp < 0)
        throw OpenMMException("ShellIntegrator: the temperature cannot be negative");
    temperature = temp;
}

void ShellIntegrator::setFriction(double coeff) {
    if (coeff < 0)
        throw OpenMMException("ShellIntegrator: the friction cannot be negative");
    friction = coeff;
}

void ShellIntegrator::setParallelThreshold(int n) {
    if (n < 1)
        throw OpenMMException("ShellIntegrator: the parallel threshold must be at least 1");
    parallelThreshold = n;
}

void ShellIntegrator::initialize(ContextImpl& contextRef) {
    if (owner != nullptr && &contextRef.getOwner() != owner)
        throw OpenMMException("This Integrator is already bound to a context");
    const string& platform = contextRef.getPlatform().getName();
    if (platform != "Reference" && platform != "CPU")
        throw OpenMMException("ShellIntegrator runs on the Reference and CPU platforms, not " + platform +
                              "; use openmm.LangevinMiddleIntegrator there");
    const System& system = contextRef.getSystem();
    if (system.getNumConstraints() > 0)
        throw OpenMMException("ShellIntegrator does not apply constraints, and the System has " +
                              to_string(system.getNumConstraints()));
    for (int i = 0; i < system.getNumParticles(); i++)
        if (system.isVirtualSite(i))
            throw OpenMMException("ShellIntegrator does not place virtual sites, and particle " + to_string(i) +
                                  " is one");
    context = &contextRef;
    owner = &contextRef.getOwner();
    inverseMass.resize(system.getNumParticles());
    for (int i = 0; i < system.getNumParticles(); i++) {
        double m = system.getParticleMass(i);
        inverseMass[i] = m == 0 ? 0 : 1 / m;
    }
    int s = seed;
    if (s == 0)  // as OpenMM's integrators: a new seed every time
        s = (int) (random_device()() & 0x7fffffff) | 1;
    key = keyOf(s);
    cachedTemperature = -1;
    // The CPU platform's thread count ("Threads"); the Reference platform runs on one thread.
    int threads = 1;
    if (platform == "CPU")
        threads = std::stoi(contextRef.getPlatform().getPropertyValue(contextRef.getOwner(), "Threads"));
    pool.reset();
    if (threads > 1 && system.getNumParticles() >= parallelThreshold)
        pool = SpinPool::of(&contextRef, threads);
}

void ShellIntegrator::cleanup() {
    pool.reset();
    context = nullptr;
}

void ShellIntegrator::step(int steps) {
    if (context == nullptr)
        throw OpenMMException("This Integrator is not bound to a context!");
    for (int i = 0; i < steps; i++) {
        context->updateContextState();
        context->calcForcesAndEnergy(true, false, getIntegrationForceGroups());
        advance();
    }
}

void ShellIntegrator::advance() {
    auto* data = reinterpret_cast<ReferencePlatform::PlatformData*>(context->getPlatformData());
    Vec3* x = data->positions->data();
    Vec3* v = data->velocities->data();
    const Vec3* f = data->forces->data();
    const int n = (int) inverseMass.size();
    if (temperature != cachedTemperature) {
        noiseFactor.resize(n);
        for (int i = 0; i < n; i++)
            noiseFactor[i] = sqrt(BOLTZ * temperature * inverseMass[i]);
        cachedTemperature = temperature;
    }
    const double dt = getStepSize(), halfdt = 0.5 * dt;
    const double vscale = exp(-dt * friction), noisescale = sqrt(1 - vscale * vscale);
    const long long stepIndex = data->stepCount;
    const uint64_t k = key;
    const double* im = inverseMass.data();
    const double* nf = noiseFactor.data();
    const Ziggurat& zig = ziggurat();
    auto run = [&](int begin, int end) {
        for (int i = begin; i < end; i++) {
            if (im[i] == 0.0)
                continue;
            const Vec3 r = beadNormals(zig, k, stepIndex, i);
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

double ShellIntegrator::computeKineticEnergy() {
    auto* data = reinterpret_cast<ReferencePlatform::PlatformData*>(context->getPlatformData());
    const vector<Vec3>& v = *data->velocities;
    double energy = 0;
    for (size_t i = 0; i < inverseMass.size(); i++)
        if (inverseMass[i] != 0)
            energy += v[i].dot(v[i]) / inverseMass[i];
    return 0.5 * energy;
}

// The checkpoint holds the generator's key (the seed in use, which seed 0 picked at random); the
// step count that keys each step's noise is in the Context's own part of the checkpoint.
static const char CHECKPOINT_TAG[16] = {'S', 'h', 'e', 'l', 'l', 'I', 'n', 't', 'e', 'g', 'r', 'a', 't', 'o', 'r', '1'};

void ShellIntegrator::createCheckpoint(ostream& stream) const {
    stream.write(CHECKPOINT_TAG, sizeof(CHECKPOINT_TAG));
    stream.write((const char*) &key, sizeof(key));
}

void ShellIntegrator::loadCheckpoint(istream& stream) {
    char tag[sizeof(CHECKPOINT_TAG)];
    stream.read(tag, sizeof(tag));
    if (!stream || !std::equal(tag, tag + sizeof(tag), CHECKPOINT_TAG))
        throw OpenMMException("loadCheckpoint: the checkpoint was not written by a ShellIntegrator");
    stream.read((char*) &key, sizeof(key));
}

} // namespace OmmCoreShell
