#include "ShellIntegrator.h"
#include "ShellKernels.h"
#include "internal/ShellNoise.h"
#include "openmm/Context.h"
#include "openmm/OpenMMException.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include <algorithm>
#include <istream>
#include <ostream>
#include <random>
#include <string>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

uint64_t ShellIntegrator::keyOf(int s) { return noise::keyOf(s); }

void ShellIntegrator::normals(uint64_t key, long long step, int particle, double out[3]) {
    const Vec3 r = noise::particleNormals(noise::ziggurat(), key, step, particle);
    for (int k = 0; k < 3; k++)
        out[k] = r[k];
}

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
    int s = seed;
    if (s == 0)  // as OpenMM's integrators: a new seed every time
        s = (int) (random_device()() & 0x7fffffff) | 1;
    key = keyOf(s);
    kernel = contextRef.getPlatform().createKernel(IntegrateShellStepKernel::Name(), contextRef);
    kernel.getAs<IntegrateShellStepKernel>().initialize(system, *this);
}

void ShellIntegrator::cleanup() {
    kernel = Kernel();
    context = nullptr;
}

vector<string> ShellIntegrator::getKernelNames() { return {IntegrateShellStepKernel::Name()}; }

void ShellIntegrator::step(int steps) {
    if (context == nullptr)
        throw OpenMMException("This Integrator is not bound to a context!");
    for (int i = 0; i < steps; i++) {
        context->updateContextState();
        context->calcForcesAndEnergy(true, false, getIntegrationForceGroups());
        kernel.getAs<IntegrateShellStepKernel>().execute(*context, *this);
    }
}

double ShellIntegrator::computeKineticEnergy() {
    return kernel.getAs<IntegrateShellStepKernel>().computeKineticEnergy(*context, *this);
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
