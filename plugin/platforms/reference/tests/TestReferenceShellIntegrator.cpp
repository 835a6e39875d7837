// ShellIntegrator on the Reference and CPU platforms: at temperature 0 its trajectory is
// LangevinMiddleIntegrator's (same scheme, same arithmetic); at temperature T free particles reach
// the kinetic energy of equipartition; the trajectory is the same on 1 and 2 threads; a Context
// restored from a checkpoint continues with the noise of one that never stopped.
#include "ShellForce.h"
#include "ShellIntegrator.h"
#include "ReferenceShellKernelFactory.h"
#include "openmm/Context.h"
#include "openmm/LangevinMiddleIntegrator.h"
#include "openmm/OpenMMException.h"
#include "openmm/Platform.h"
#include "openmm/State.h"
#include "openmm/System.h"
#include "openmm/internal/AssertionUtilities.h"
#include <cmath>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

using namespace OmmCoreShell;
using namespace OpenMM;
using namespace std;

static const double BOLTZ = 0.0083144626181532395;  // kJ/(mol K), OpenMM's value

// A chain of n beads with bonds and angles (a ShellForce each), stretched so that it moves.
static System* chain(int n) {
    System* system = new System();
    auto stretch = new ShellForce("stretch");
    auto bend = new ShellForce("bend");
    for (int i = 0; i < n; i++)
        system->addParticle(1.0 + 0.01 * (i % 7));
    for (int i = 0; i + 1 < n; i++)
        stretch->addTerm({i, i + 1}, 0.1);
    for (int i = 0; i + 2 < n; i++)
        bend->addTerm({i, i + 1, i + 2}, 3.0);
    stretch->setParameterDefault("shell_ks", 500.0);
    bend->setParameterDefault("shell_kb", 20.0);
    system->addForce(stretch);
    system->addForce(bend);
    return system;
}

static vector<Vec3> start(int n) {
    vector<Vec3> x(n);
    for (int i = 0; i < n; i++)
        x[i] = Vec3(0.12 * i, 0.02 * sin(1.3 * i), 0.01 * cos(0.7 * i));
    return x;
}

static void testZeroTemperatureIsLangevinMiddle(Platform& platform, const map<string, string>& props) {
    const int n = 50;
    System* system = chain(n);
    ShellIntegrator mine(0.0, 5.0, 0.002);
    LangevinMiddleIntegrator theirs(0.0, 5.0, 0.002);
    Context a(*system, mine, platform, props), b(*system, theirs, platform, props);
    a.setPositions(start(n));
    b.setPositions(start(n));
    mine.step(100);
    theirs.step(100);
    State sa = a.getState(State::Positions | State::Velocities), sb = b.getState(State::Positions | State::Velocities);
    double moved = 0;
    for (int i = 0; i < n; i++) {
        for (int k = 0; k < 3; k++) {
            ASSERT_EQUAL(sb.getPositions()[i][k], sa.getPositions()[i][k]);
            ASSERT_EQUAL(sb.getVelocities()[i][k], sa.getVelocities()[i][k]);
        }
        moved = max(moved, fabs(sa.getPositions()[i][0] - start(n)[i][0]));
    }
    ASSERT(moved > 1e-3);
    ASSERT_EQUAL_TOL(0.002 * 100, sa.getTime(), 1e-12);
    ASSERT_EQUAL(100, (int) sa.getStepCount());
    delete system;
}

static void testEquipartition(Platform& platform) {
    const int n = 3000;
    const double T = 300.0;
    System system;
    for (int i = 0; i < n; i++)
        system.addParticle(1.0 + (i % 3));
    system.addParticle(0.0);  // a fixed particle: never moves
    ShellIntegrator integrator(T, 20.0, 0.004);
    integrator.setRandomNumberSeed(5);
    Context context(system, integrator, platform);
    vector<Vec3> x(n + 1, Vec3(0, 0, 0));
    x[n] = Vec3(1, 2, 3);
    context.setPositions(x);
    integrator.step(100);  // 8 relaxation times
    double sum = 0;
    const int samples = 100;
    for (int s = 0; s < samples; s++) {
        integrator.step(1);
        sum += context.getState(State::Energy).getKineticEnergy();
    }
    // <KE> = 3/2 N kT; the mean of 100 correlated samples of a sum over 3000 particles: ~1% noise
    ASSERT_EQUAL_TOL(1.5 * n * BOLTZ * T, sum / samples, 0.03);
    Vec3 fixed = context.getState(State::Positions).getPositions()[n];
    ASSERT_EQUAL_VEC(Vec3(1, 2, 3), fixed, 0);
}

// Free particles (no forces): what the integrator alone does, on the pool's threads.
static vector<Vec3> run(Platform& platform, const map<string, string>& props, int steps) {
    const int n = 61;
    System system;
    for (int i = 0; i < n; i++)
        system.addParticle(1.0 + 0.5 * (i % 4));
    ShellIntegrator integrator(300.0, 1.0, 0.002);
    integrator.setRandomNumberSeed(17);
    integrator.setParallelThreshold(1);
    Context context(system, integrator, platform, props);
    context.setPositions(start(n));
    integrator.step(steps);
    return context.getState(State::Positions).getPositions();
}

static void testThreadsAndCheckpoints(Platform& cpu) {
    // the noise, and so the trajectory, does not depend on the thread count
    vector<Vec3> one = run(cpu, {{"Threads", "1"}}, 50), two = run(cpu, {{"Threads", "2"}}, 50);
    double moved = 0;
    for (size_t i = 0; i < one.size(); i++) {
        ASSERT_EQUAL_VEC(one[i], two[i], 0);
        moved = max(moved, fabs(one[i][1] - start(61)[i][1]));
    }
    ASSERT(moved > 1e-3);
    // a checkpoint continues the same noise, bitwise
    const int n = 60;
    System* system = chain(n);
    ShellIntegrator integrator(300.0, 1.0, 0.002);
    integrator.setRandomNumberSeed(0);  // a random seed: the checkpoint must carry it
    Context context(*system, integrator, cpu, {{"Threads", "2"}});
    context.setPositions(start(n));
    integrator.step(20);
    stringstream checkpoint;
    context.createCheckpoint(checkpoint);
    integrator.step(30);
    vector<Vec3> straight = context.getState(State::Positions).getPositions();
    ShellIntegrator other(300.0, 1.0, 0.002);
    Context restored(*system, other, cpu, {{"Threads", "2"}});
    restored.loadCheckpoint(checkpoint);
    other.step(30);
    vector<Vec3> resumed = restored.getState(State::Positions).getPositions();
    for (int i = 0; i < n; i++)
        ASSERT_EQUAL_VEC(straight[i], resumed[i], 0);
    delete system;
}

static void testRefusals(Platform& platform) {
    System system;
    system.addParticle(1.0);
    system.addParticle(1.0);
    system.addConstraint(0, 1, 0.1);
    ShellIntegrator integrator(300.0, 1.0, 0.002);
    bool thrown = false;
    try {
        Context context(system, integrator, platform);
    } catch (const OpenMMException& e) {
        thrown = string(e.what()).find("constraints") != string::npos;
    }
    ASSERT(thrown);
}

int main() {
    try {
        Platform::loadPluginLibrary(string(OPENMM_PLUGIN_DIR) + "/libOpenMMCPU.so");
        registerOmmCoreShellReferenceKernelFactories();
        Platform& reference = Platform::getPlatformByName("Reference");
        Platform& cpu = Platform::getPlatformByName("CPU");
        testZeroTemperatureIsLangevinMiddle(reference, {});
        testZeroTemperatureIsLangevinMiddle(cpu, {{"Threads", "1"}});
        testEquipartition(reference);
        testEquipartition(cpu);
        testThreadsAndCheckpoints(cpu);
        testRefusals(reference);
    } catch (const exception& e) {
        cout << "exception: " << e.what() << endl;
        return 1;
    }
    cout << "Done" << endl;
    return 0;
}
