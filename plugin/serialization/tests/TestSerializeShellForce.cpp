// XML round trips: a ShellForce of every kind and plasticity, and a ShellIntegrator, come back with
// every field; a System holding ShellForces, deserialized, gives the same energy and forces.
#include "ShellForce.h"
#include "ShellIntegrator.h"
#include "ReferenceShellKernelFactory.h"
#include "openmm/Context.h"
#include "openmm/Platform.h"
#include "openmm/State.h"
#include "openmm/System.h"
#include "openmm/VerletIntegrator.h"
#include "openmm/internal/AssertionUtilities.h"
#include "openmm/serialization/XmlSerializer.h"
#include <cmath>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace OmmCoreShell;
using namespace OpenMM;
using namespace std;

extern "C" void registerOmmCoreShellSerializationProxies();

static ShellForce* make(const string& kind, const string& plasticity) {
    ShellForce* f = new ShellForce(kind, plasticity);
    const int per = f->getParticlesPerTerm();
    for (int t = 0; t < 5; t++) {
        vector<int> p;
        for (int k = 0; k < per; k++)
            p.push_back((per == 1 ? t : t + k) % 8);
        f->addTerm(p, 0.1 + 0.37 * t + 1e-13);
    }
    for (int i = 0; i < f->getNumGlobalParameters(); i++)
        f->setGlobalParameterDefaultValue(i, 1.0 / 3 + i);
    f->setForceGroup(3);
    f->setName("shell_" + kind);
    f->setNumThreads(2);
    f->setParallelThreshold(77);
    if (kind == "wca") {
        f->addExclusions({0, 1, 2, 3});
        f->setSkin(0.125);
    }
    return f;
}

static void testForceRoundTrip() {
    for (const string& kind : ShellForce::kindNames())
        for (const string& plasticity : ShellForce::plasticityNames()) {
            if (kind != "bend" && plasticity != "none")
                continue;
            ShellForce* force = make(kind, plasticity);
            stringstream buffer;
            XmlSerializer::serialize<Force>(force, "Force", buffer);
            Force* copy = XmlSerializer::deserialize<Force>(buffer);
            ShellForce* f2 = dynamic_cast<ShellForce*>(copy);
            ASSERT(f2 != nullptr);
            ASSERT_EQUAL(force->getKind(), f2->getKind());
            ASSERT_EQUAL(force->getPlasticity(), f2->getPlasticity());
            ASSERT_EQUAL(force->getForceGroup(), f2->getForceGroup());
            ASSERT_EQUAL(force->getName(), f2->getName());
            ASSERT_EQUAL(force->getNumThreads(), f2->getNumThreads());
            ASSERT_EQUAL(force->getParallelThreshold(), f2->getParallelThreshold());
            ASSERT(force->getParticles() == f2->getParticles());
            ASSERT(force->getRestValues() == f2->getRestValues());  // exactly: doubles are written in full
            ASSERT(force->getExclusions() == f2->getExclusions());
            ASSERT_EQUAL(force->getSkin(), f2->getSkin());
            ASSERT_EQUAL(force->getNumGlobalParameters(), f2->getNumGlobalParameters());
            for (int i = 0; i < force->getNumGlobalParameters(); i++) {
                ASSERT_EQUAL(force->getGlobalParameterName(i), f2->getGlobalParameterName(i));
                ASSERT_EQUAL(force->getGlobalParameterDefaultValue(i), f2->getGlobalParameterDefaultValue(i));
            }
            delete force;
            delete copy;
        }
}

static void testIntegratorRoundTrip() {
    ShellIntegrator integrator(301.5, 2.25, 0.0021);
    integrator.setRandomNumberSeed(12345);
    integrator.setParallelThreshold(99);
    integrator.setIntegrationForceGroups(5);
    integrator.setConstraintTolerance(1e-6);
    stringstream buffer;
    XmlSerializer::serialize<Integrator>(&integrator, "Integrator", buffer);
    Integrator* copy = XmlSerializer::deserialize<Integrator>(buffer);
    ShellIntegrator* i2 = dynamic_cast<ShellIntegrator*>(copy);
    ASSERT(i2 != nullptr);
    ASSERT_EQUAL(integrator.getTemperature(), i2->getTemperature());
    ASSERT_EQUAL(integrator.getFriction(), i2->getFriction());
    ASSERT_EQUAL(integrator.getStepSize(), i2->getStepSize());
    ASSERT_EQUAL(integrator.getRandomNumberSeed(), i2->getRandomNumberSeed());
    ASSERT_EQUAL(integrator.getParallelThreshold(), i2->getParallelThreshold());
    ASSERT_EQUAL(integrator.getIntegrationForceGroups(), i2->getIntegrationForceGroups());
    ASSERT_EQUAL(integrator.getConstraintTolerance(), i2->getConstraintTolerance());
    delete copy;
}

static void testSystemEnergy() {
    System system;
    for (int i = 0; i < 8; i++)
        system.addParticle(1.0);
    for (const string kind : {"stretch", "bend", "wca"})
        system.addForce(make(kind, kind == string("bend") ? "softening" : "none"));
    stringstream buffer;
    XmlSerializer::serialize<System>(&system, "System", buffer);
    System* copy = XmlSerializer::deserialize<System>(buffer);
    vector<Vec3> x;
    for (int i = 0; i < 8; i++)
        x.push_back(Vec3(0.3 * i, 0.2 * sin(i), 0.1 * cos(2 * i)));
    Platform& reference = Platform::getPlatformByName("Reference");
    VerletIntegrator i1(1e-4), i2(1e-4);
    Context a(system, i1, reference), b(*copy, i2, reference);
    a.setPositions(x);
    b.setPositions(x);
    State sa = a.getState(State::Energy | State::Forces), sb = b.getState(State::Energy | State::Forces);
    ASSERT(sa.getPotentialEnergy() != 0);
    ASSERT_EQUAL(sa.getPotentialEnergy(), sb.getPotentialEnergy());
    for (int i = 0; i < 8; i++)
        ASSERT_EQUAL_VEC(sa.getForces()[i], sb.getForces()[i], 0);
    delete copy;
}

int main() {
    try {
        registerOmmCoreShellSerializationProxies();
        registerOmmCoreShellReferenceKernelFactories();
        testForceRoundTrip();
        testIntegratorRoundTrip();
        testSystemEnergy();
    } catch (const exception& e) {
        cout << "exception: " << e.what() << endl;
        return 1;
    }
    cout << "Done" << endl;
    return 0;
}
