// Coulomb friction of ShellIntegrator (Reference and CPU platforms), at temperature 0 and without
// Langevin friction, against Coulomb's law worked by hand:
// - a bead pressed on the core by a known normal force N (a constant inward pull, balanced by the
//   core's WCA wall at the distance where the wall pushes N) and launched along the axis at v0
//   slows at mu N / m and stops after v0^2 m / (2 mu N), having dissipated mu N times that distance
//   (its kinetic energy);
// - pulled along the axis by F below mu N it does not move at all and dissipates nothing; above,
//   it accelerates at (F - mu N) / m;
// - on a wall, a bead launched sideways stops as on the core;
// - the trajectory and the friction's totals are the same on 1 and 2 threads (bitwise), and a
//   checkpoint continues them bitwise.
#include "ShellForce.h"
#include "ShellIntegrator.h"
#include "ReferenceShellKernelFactory.h"
#include "openmm/Context.h"
#include "openmm/CustomExternalForce.h"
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

static const double R = 5.0, EPS = 1.0, SIGMA = 0.5, MASS = 2.0;

static double push(double d) {
    const double q = pow(SIGMA / d, 6);
    return 24 * EPS * q * (2 * q - 1) / d;
}

// The gap d at which the core's WCA wall pushes n (bisection: the push falls with d).
static double gapOf(double n) {
    double lo = 0.5 * SIGMA, hi = pow(2.0, 1.0 / 6.0) * SIGMA;
    for (int k = 0; k < 200; k++) {
        const double mid = 0.5 * (lo + hi);
        (push(mid) > n ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

// n beads around the core (each pressed inward by normalForce), pulled along z by pull.
static System* pressedOnCore(int n, double normalForce, double pull) {
    System* system = new System();
    auto core = new ShellForce("core");
    auto press = new CustomExternalForce("fn*sqrt(x*x + y*y) - fz*z");
    press->addGlobalParameter("fn", normalForce);
    press->addGlobalParameter("fz", pull);
    for (int i = 0; i < n; i++) {
        system->addParticle(MASS);
        core->addTerm({i});
        press->addParticle(i, {});
    }
    core->setParameterDefault("core_radius", R);
    core->setParameterDefault("core_eps", EPS);
    core->setParameterDefault("core_sigma", SIGMA);
    system->addForce(core);
    system->addForce(press);
    return system;
}

static void testSlidesAndStops(Platform& platform) {
    const double n = 20.0, mu = 0.3, v0 = 1.0, dt = 1e-4;
    System* system = pressedOnCore(1, n, 0.0);
    ShellIntegrator integrator(0.0, 0.0, dt);
    integrator.setCoreFriction(mu);
    Context context(*system, integrator, platform);
    context.setPositions({Vec3(R + gapOf(n), 0, 0)});
    context.setVelocities({Vec3(0, 0, v0)});
    const double a = mu * n / MASS, tStop = v0 / a;
    integrator.step((int) (0.5 * tStop / dt));  // half way: v = v0 - a t
    State s = context.getState(State::Velocities | State::Positions);
    const double t = s.getTime();
    ASSERT_EQUAL_TOL(v0 - a * t, s.getVelocities()[0][2], 1e-9);
    ASSERT_EQUAL_TOL(mu * n, -integrator.getCoreFrictionForceZ(), 1e-9);
    integrator.step((int) (tStop / dt));  // long stopped
    s = context.getState(State::Velocities | State::Positions);
    ASSERT_EQUAL_TOL(0.0, s.getVelocities()[0][2], 0);
    // the stopping distance v0^2 m / (2 mu N), up to the discrete sum's v0 dt / 2
    ASSERT_EQUAL_TOL(v0 * v0 / (2 * a), s.getPositions()[0][2], v0 * dt);
    // friction dissipated mu N times the distance slid: the bead's kinetic energy, up to the
    // scheme's half-step offset m v0 a dt / 2 between the velocity and the positions
    const double z = s.getPositions()[0][2];
    ASSERT_EQUAL_TOL(mu * n * z, integrator.getFrictionWork(), 1e-12);
    ASSERT(fabs(integrator.getFrictionWork() - 0.5 * MASS * v0 * v0) <= 0.51 * MASS * v0 * a * dt);
    ASSERT_EQUAL_TOL(0.0, integrator.getCoreFrictionForceZ(), 0);
    delete system;
}

static void testSticksBelowThreshold(Platform& platform) {
    const double n = 20.0, mu = 0.3, dt = 1e-3;
    for (double ratio : {0.999, 1.5}) {
        const double pull = ratio * mu * n;
        System* system = pressedOnCore(1, n, pull);
        ShellIntegrator integrator(0.0, 0.0, dt);
        integrator.setCoreFriction(mu);
        Context context(*system, integrator, platform);
        context.setPositions({Vec3(R + gapOf(n), 0, 0)});
        const int steps = 2000;
        integrator.step(steps);
        State s = context.getState(State::Positions | State::Velocities);
        const double z = s.getPositions()[0][2];
        if (ratio < 1) {
            ASSERT_EQUAL_TOL(0.0, z, 0);  // not a bit
            ASSERT_EQUAL_TOL(-pull, integrator.getCoreFrictionForceZ(), 1e-12);  // holds the pull
            ASSERT_EQUAL_TOL(0.0, integrator.getFrictionWork(), 0);  // and dissipates nothing
        } else {
            // slides at (pull - mu N) / m: z_k = a dt^2 k (k + 1) / 2 for the scheme's kick-drift
            const double a = (pull - mu * n) / MASS;
            ASSERT_EQUAL_TOL(a * dt * dt * steps * (steps + 1) / 2, z, 1e-9);
            ASSERT_EQUAL_TOL(-mu * n, integrator.getCoreFrictionForceZ(), 1e-9);
            ASSERT_EQUAL_TOL(mu * n * z, integrator.getFrictionWork(), 1e-9);
        }
        delete system;
    }
}

static void testWall(Platform& platform) {
    // a bead pressed on the moving wall (z = 10) by a pull +fz, launched sideways
    const double n = 10.0, mu = 0.5, v0 = 0.4, dt = 1e-4;
    System system;
    system.addParticle(MASS);
    auto wall = new ShellForce("wall_moving");
    wall->addTerm({0});
    wall->setParameterDefault("wall_moving_z", 10.0);
    wall->setParameterDefault("wall_eps", EPS);
    wall->setParameterDefault("wall_sigma", SIGMA);
    system.addForce(wall);
    auto fixed = new ShellForce("wall_fixed");  // far away: must not act
    fixed->addTerm({0});
    fixed->setParameterDefault("wall_fixed_z", -10.0);
    fixed->setParameterDefault("wall_eps", EPS);
    fixed->setParameterDefault("wall_sigma", SIGMA);
    system.addForce(fixed);
    auto press = new CustomExternalForce("-fz*z");
    press->addGlobalParameter("fz", n);
    press->addParticle(0, {});
    system.addForce(press);
    ShellIntegrator integrator(0.0, 0.0, dt);
    integrator.setWallFriction(mu);
    Context context(system, integrator, platform);
    context.setPositions({Vec3(1, 2, 10 - gapOf(n))});
    context.setVelocities({Vec3(0.6 * v0, 0.8 * v0, 0)});
    const double a = mu * n / MASS;
    integrator.step((int) (2 * v0 / a / dt));
    State s = context.getState(State::Positions | State::Velocities);
    const double dist = v0 * v0 / (2 * a);
    ASSERT_EQUAL_TOL(1 + 0.6 * dist, s.getPositions()[0][0], 1e-4);
    ASSERT_EQUAL_TOL(2 + 0.8 * dist, s.getPositions()[0][1], 1e-4);
    ASSERT_EQUAL_TOL(0.0, s.getVelocities()[0][0], 0);
    const double slid = sqrt(pow(s.getPositions()[0][0] - 1, 2) + pow(s.getPositions()[0][1] - 2, 2));
    ASSERT_EQUAL_TOL(mu * n * slid, integrator.getFrictionWork(), 1e-12);
    ASSERT_EQUAL_TOL(0.0, integrator.getCoreFrictionForceZ(), 0);  // walls: no core force
}

// Many beads at random around the core, warm, with Langevin friction: what the pool's threads do.
static void run(Platform& cpu, const string& threads, int steps, vector<Vec3>& x, double& work, double& fz,
                string* checkpoint = nullptr, int resumeAt = -1) {
    const int n = 997;
    System* system = pressedOnCore(n, 15.0, 2.0);
    ShellIntegrator integrator(50.0, 1.0, 1e-3);
    integrator.setRandomNumberSeed(5);
    integrator.setParallelThreshold(1);
    integrator.setCoreFriction(0.2);
    Context context(*system, integrator, cpu, {{"Threads", threads}});
    vector<Vec3> x0(n), v0(n);
    const double d = gapOf(15.0);
    for (int i = 0; i < n; i++) {
        const double phi = 0.37 * i;
        x0[i] = Vec3((R + d * (0.9 + 0.002 * (i % 50))) * cos(phi), (R + d) * sin(phi), 0.01 * i);
        v0[i] = Vec3(0.1 * sin(1.7 * i), 0.1 * cos(0.3 * i), 0.5 * sin(0.9 * i));
    }
    context.setPositions(x0);
    context.setVelocities(v0);
    if (resumeAt >= 0) {
        integrator.step(resumeAt);
        stringstream out;
        context.createCheckpoint(out);
        *checkpoint = out.str();
        ShellIntegrator other(50.0, 1.0, 1e-3);
        other.setParallelThreshold(1);
        other.setCoreFriction(0.2);
        Context restored(*system, other, cpu, {{"Threads", threads}});
        stringstream in(*checkpoint);
        restored.loadCheckpoint(in);
        other.step(steps - resumeAt);
        x = restored.getState(State::Positions).getPositions();
        work = other.getFrictionWork();
        fz = other.getCoreFrictionForceZ();
    } else {
        integrator.step(steps);
        x = context.getState(State::Positions).getPositions();
        work = integrator.getFrictionWork();
        fz = integrator.getCoreFrictionForceZ();
    }
    delete system;
}

static void testThreadsAndCheckpoints(Platform& cpu) {
    vector<Vec3> a, b, c;
    double wa, wb, wc, fa, fb, fc;
    string checkpoint;
    run(cpu, "1", 300, a, wa, fa);
    run(cpu, "2", 300, b, wb, fb);
    run(cpu, "2", 300, c, wc, fc, &checkpoint, 170);
    ASSERT(wa > 1.0);  // friction did work
    ASSERT_EQUAL_TOL(wa, wb, 0);
    ASSERT_EQUAL_TOL(wa, wc, 0);
    ASSERT_EQUAL_TOL(fa, fb, 0);
    ASSERT_EQUAL_TOL(fa, fc, 0);
    for (size_t i = 0; i < a.size(); i++) {
        ASSERT_EQUAL_VEC(a[i], b[i], 0);
        ASSERT_EQUAL_VEC(a[i], c[i], 0);
    }
}

static void testRefusals(Platform& platform) {
    ShellIntegrator integrator(0.0, 1.0, 1e-3);
    for (double bad : {-0.1, (double) NAN, (double) INFINITY}) {
        bool thrown = false;
        try {
            integrator.setCoreFriction(bad);
        } catch (const OpenMMException& e) {
            thrown = string(e.what()).find("core friction") != string::npos;
        }
        ASSERT(thrown);
    }
    // friction on the core of a System without one: the missing parameter is named
    System system;
    system.addParticle(1.0);
    integrator.setCoreFriction(0.1);
    Context context(system, integrator, platform);
    context.setPositions({Vec3(1, 0, 0)});
    bool thrown = false;
    try {
        integrator.step(1);
    } catch (const OpenMMException& e) {
        thrown = string(e.what()).find("core_radius") != string::npos;
    }
    ASSERT(thrown);
}

int main() {
    try {
        Platform::loadPluginLibrary(string(OPENMM_PLUGIN_DIR) + "/libOpenMMCPU.so");
        registerOmmCoreShellReferenceKernelFactories();
        Platform& reference = Platform::getPlatformByName("Reference");
        Platform& cpu = Platform::getPlatformByName("CPU");
        testSlidesAndStops(reference);
        testSticksBelowThreshold(reference);
        testSticksBelowThreshold(cpu);
        testWall(reference);
        testThreadsAndCheckpoints(cpu);
        testRefusals(reference);
    } catch (const exception& e) {
        cout << "exception: " << e.what() << endl;
        return 1;
    }
    cout << "Done" << endl;
    return 0;
}
