// ShellForce on the Reference and CPU platforms (1 and 2 threads): for every kind and plasticity,
// the forces equal minus the gradient of the energy by central finite differences, the energy equals
// a direct evaluation of the formula of ShellForce.h, energy-only and force evaluations agree, the
// global parameters are read from the Context, and updateParametersInContext changes the energy.
#include "ShellForce.h"
#include "ReferenceShellKernelFactory.h"
#include "openmm/Context.h"
#include "openmm/OpenMMException.h"
#include "openmm/Platform.h"
#include "openmm/State.h"
#include "openmm/System.h"
#include "openmm/VerletIntegrator.h"
#include "openmm/internal/AssertionUtilities.h"
#include <cmath>
#include <iostream>
#include <map>
#include <random>
#include <string>
#include <vector>

using namespace OmmCoreShell;
using namespace OpenMM;
using namespace std;

static const double WCA_RANGE = pow(2.0, 1.0 / 6.0);

static double wcaEnergy(double d, double eps, double sigma) {
    if (d > WCA_RANGE * sigma)
        return 0;
    double s6 = pow(sigma / d, 6);
    return eps * (4 * s6 * (s6 - 1) + 1);
}

// The energy of a ShellForce by the formulas of ShellForce.h, written out independently (acos for
// the angle, no series, no lists).
static double directEnergy(const ShellForce& f, const vector<Vec3>& x, const map<string, double>& p) {
    double e = 0;
    const vector<int>& a = f.getParticles();
    const string kind = f.getKind();
    for (int t = 0; t < f.getNumTerms(); t++) {
        const double rest = f.getRestValue(t);
        if (kind == "stretch") {
            Vec3 d = x[a[2 * t + 1]] - x[a[2 * t]];
            double dr = sqrt(d.dot(d)) - rest;
            e += 0.5 * p.at("shell_ks") * dr * dr;
        } else if (kind == "bend") {
            Vec3 u = x[a[3 * t]] - x[a[3 * t + 1]], w = x[a[3 * t + 2]] - x[a[3 * t + 1]];
            double theta = acos(u.dot(w) / sqrt(u.dot(u) * w.dot(w))), d = theta - rest, kb = p.at("shell_kb");
            string pl = f.getPlasticity();
            double dy = pl == "none" ? 0 : p.at("shell_yield"), beyond = fabs(d) - dy;
            if (pl == "none")
                e += kb * d * d / 2;
            else if (pl == "softening")
                e += kb * (d * d / 2 - pow(max(0.0, beyond), 2) / 4);
            else if (pl == "permanent_set")
                e += kb * (d * d / 2 - pow(max(0.0, beyond), 2) / 2);
            else
                e += beyond < 0 ? kb * d * d / 2 : kb * (d * d + dy * dy) / 4;
        } else if (kind == "core") {
            const Vec3& q = x[a[t]];
            e += wcaEnergy(sqrt(q[0] * q[0] + q[1] * q[1]) - p.at("core_radius"), p.at("core_eps"), p.at("core_sigma"));
        } else if (kind == "wall_fixed") {
            e += wcaEnergy(x[a[t]][2] - p.at("wall_fixed_z"), p.at("wall_eps"), p.at("wall_sigma"));
        } else if (kind == "wall_moving") {
            e += wcaEnergy(p.at("wall_moving_z") - x[a[t]][2], p.at("wall_eps"), p.at("wall_sigma"));
        }
    }
    if (kind == "wca") {
        map<pair<int, int>, bool> excluded;
        const vector<int>& ex = f.getExclusions();
        for (size_t k = 0; k + 1 < ex.size(); k += 2)
            excluded[{min(ex[k], ex[k + 1]), max(ex[k], ex[k + 1])}] = true;
        for (int s = 0; s < f.getNumTerms(); s++)
            for (int t = s + 1; t < f.getNumTerms(); t++) {
                int i = a[s], j = a[t];
                if (excluded.count({min(i, j), max(i, j)}))
                    continue;
                Vec3 d = x[i] - x[j];
                e += wcaEnergy(sqrt(d.dot(d)), p.at("wca_eps"), 0.5 * (f.getRestValue(s) + f.getRestValue(t)));
            }
    }
    return e;
}

struct Case {
    ShellForce* force;
    map<string, double> params;
};

// A crumpled strip of beads: every kind has terms in and out of range, angles far from their rest.
static vector<Vec3> positions(int n, mt19937& rng) {
    uniform_real_distribution<double> u(-0.25, 0.25);
    vector<Vec3> x(n);
    for (int i = 0; i < n; i++) {
        double phi = 0.35 * i;
        x[i] = Vec3(1.05 * cos(phi) + u(rng), 1.05 * sin(phi) + u(rng), 0.12 * i + u(rng));
    }
    return x;
}

static vector<Case> cases(int n) {
    vector<Case> out;
    mt19937 rng(7);
    uniform_real_distribution<double> r0(0.3, 0.6), th(2.3, 3.1), sg(0.7, 1.1);
    auto stretch = new ShellForce("stretch");
    for (int i = 0; i + 1 < n; i++)
        stretch->addTerm({i, i + 1}, r0(rng));
    stretch->addTerm({0, n - 1}, 1.0);
    out.push_back({stretch, {{"shell_ks", 7.0}}});
    for (const string& pl : ShellForce::plasticityNames()) {
        auto bend = new ShellForce("bend", pl);
        for (int i = 0; i + 2 < n; i++)
            bend->addTerm({i, i + 1, i + 2}, th(rng));
        map<string, double> p = {{"shell_kb", 3.0}};
        if (pl != "none")
            p["shell_yield"] = 0.2;
        out.push_back({bend, p});
    }
    vector<int> all;
    for (int i = 0; i < n; i++)
        all.push_back(i);
    auto core = new ShellForce("core");
    auto wf = new ShellForce("wall_fixed");
    auto wm = new ShellForce("wall_moving");
    auto wca = new ShellForce("wca");
    vector<double> sigmas;
    for (int i = 0; i < n; i++)
        sigmas.push_back(sg(rng));
    core->addTerms(all, vector<double>(n, 0.0));
    wf->addTerms(all, vector<double>(n, 0.0));
    wm->addTerms(all, vector<double>(n, 0.0));
    wca->addTerms(all, sigmas);
    vector<int> pairs;
    for (int i = 0; i + 1 < n; i += 3)
        pairs.insert(pairs.end(), {i, i + 1});
    wca->addExclusions(pairs);
    wca->setSkin(0.2);
    out.push_back({core, {{"core_radius", 0.3}, {"core_eps", 1.5}, {"core_sigma", 0.7}}});
    out.push_back({wf, {{"wall_fixed_z", -0.5}, {"wall_eps", 1.2}, {"wall_sigma", 0.6}}});
    out.push_back({wm, {{"wall_moving_z", 0.12 * (n - 1) + 0.5}, {"wall_eps", 1.2}, {"wall_sigma", 0.6}}});
    out.push_back({wca, {{"wca_eps", 0.8}}});
    for (Case& c : out)
        for (auto& kv : c.params)
            c.force->setParameterDefault(kv.first, kv.second);
    return out;
}

static void testForceMatchesEnergy(Platform& platform, const map<string, string>& properties, bool threaded) {
    const int n = 40;
    mt19937 rng(11);
    for (Case& c : cases(n)) {
        System system;
        for (int i = 0; i < n; i++)
            system.addParticle(1.0);
        if (threaded)
            c.force->setParallelThreshold(0);
        c.force->setNumThreads(threaded ? 2 : 0);
        system.addForce(c.force);
        VerletIntegrator integrator(1e-4);
        Context context(system, integrator, platform, properties);
        vector<Vec3> x = positions(n, rng);
        context.setPositions(x);
        State state = context.getState(State::Energy | State::Forces);
        const string what = c.force->getKind() + "/" + c.force->getPlasticity() + " on " + platform.getName();
        const double e = state.getPotentialEnergy();
        ASSERT(e > 0);
        ASSERT_EQUAL_TOL(directEnergy(*c.force, x, c.params), e, 1e-10);
        // energy alone
        ASSERT_EQUAL_TOL(e, context.getState(State::Energy).getPotentialEnergy(), 1e-14);
        // forces: central differences of step h, error O(h^2)
        const double h = 1e-5;
        const vector<Vec3>& f = state.getForces();
        double scale = 0;
        for (const Vec3& fi : f)
            scale = max(scale, sqrt(fi.dot(fi)));
        ASSERT(scale > 0);
        for (int i = 0; i < n; i++)
            for (int k = 0; k < 3; k++) {
                vector<Vec3> y = x;
                y[i][k] = x[i][k] + h;
                context.setPositions(y);
                double ep = context.getState(State::Energy).getPotentialEnergy();
                y[i][k] = x[i][k] - h;
                context.setPositions(y);
                double em = context.getState(State::Energy).getPotentialEnergy();
                double fd = -(ep - em) / (2 * h);
                if (fabs(fd - f[i][k]) > 1e-5 * scale) {
                    cout << what << ": particle " << i << " axis " << k << " force " << f[i][k] << " finite difference " << fd << endl;
                    ASSERT_EQUAL_TOL(fd, f[i][k], 1e-5);
                }
            }
        // the global parameters are read from the Context
        const string first = c.force->getGlobalParameterName(0);
        context.setPositions(x);
        context.setParameter(first, 2 * context.getParameter(first));
        map<string, double> doubled = c.params;
        doubled[first] *= 2;
        ASSERT_EQUAL_TOL(directEnergy(*c.force, x, doubled), context.getState(State::Energy).getPotentialEnergy(), 1e-10);
        context.setParameter(first, c.params[first]);
        // rest values through updateParametersInContext
        vector<double> rest = c.force->getRestValues();
        for (double& r : rest)
            r *= 1.01;
        c.force->setRestValues(rest);
        c.force->updateParametersInContext(context);
        double moved = context.getState(State::Energy).getPotentialEnergy();
        ASSERT_EQUAL_TOL(directEnergy(*c.force, x, c.params), moved, 1e-10);
    }
}

static void testBadInput(Platform& platform) {
    System system;
    system.addParticle(1.0);
    system.addParticle(1.0);
    auto f = new ShellForce("stretch");
    f->addTerm({0, 5}, 1.0);
    system.addForce(f);
    VerletIntegrator integrator(1e-4);
    bool thrown = false;
    try {
        Context context(system, integrator, platform);
    } catch (const OpenMMException& e) {
        thrown = string(e.what()).find("out of range") != string::npos;
    }
    ASSERT(thrown);
    thrown = false;
    try {
        ShellForce("twist");
    } catch (const OpenMMException& e) {
        thrown = string(e.what()).find("unknown kind") != string::npos;
    }
    ASSERT(thrown);
}

int main() {
    try {
        Platform::loadPluginLibrary(string(OPENMM_PLUGIN_DIR) + "/libOpenMMCPU.so");
        registerOmmCoreShellReferenceKernelFactories();
        Platform& reference = Platform::getPlatformByName("Reference");
        Platform& cpu = Platform::getPlatformByName("CPU");
        testForceMatchesEnergy(reference, {}, false);
        testForceMatchesEnergy(reference, {}, true);
        testForceMatchesEnergy(cpu, {{"Threads", "1"}}, false);
        testForceMatchesEnergy(cpu, {{"Threads", "2"}}, true);
        testBadInput(reference);
    } catch (const exception& e) {
        cout << "exception: " << e.what() << endl;
        return 1;
    }
    cout << "Done" << endl;
    return 0;
}
