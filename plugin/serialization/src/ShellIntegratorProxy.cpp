// XML serialization of ShellIntegrator: the type "OmmCoreShellIntegrator", with the fields of
// OpenMM's LangevinMiddleIntegrator proxy, the parallel threshold and (version 2) the coefficients of
// Coulomb friction with the core and the walls (version 1, without them, reads as 0).
#include "ShellIntegratorProxy.h"
#include "ShellIntegrator.h"
#include "openmm/OpenMMException.h"
#include "openmm/serialization/SerializationNode.h"

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

ShellIntegratorProxy::ShellIntegratorProxy() : SerializationProxy("OmmCoreShellIntegrator") {}

void ShellIntegratorProxy::serialize(const void* object, SerializationNode& node) const {
    const ShellIntegrator& integrator = *reinterpret_cast<const ShellIntegrator*>(object);
    node.setIntProperty("version", 2);
    node.setDoubleProperty("stepSize", integrator.getStepSize());
    node.setDoubleProperty("constraintTolerance", integrator.getConstraintTolerance());
    node.setDoubleProperty("temperature", integrator.getTemperature());
    node.setDoubleProperty("friction", integrator.getFriction());
    node.setIntProperty("randomSeed", integrator.getRandomNumberSeed());
    node.setIntProperty("integrationForceGroups", integrator.getIntegrationForceGroups());
    node.setIntProperty("parallelThreshold", integrator.getParallelThreshold());
    node.setDoubleProperty("coreFriction", integrator.getCoreFriction());
    node.setDoubleProperty("wallFriction", integrator.getWallFriction());
}

void* ShellIntegratorProxy::deserialize(const SerializationNode& node) const {
    const int version = node.getIntProperty("version");
    if (version != 1 && version != 2)
        throw OpenMMException("OmmCoreShellIntegrator: unsupported version " + to_string(node.getIntProperty("version")));
    ShellIntegrator* integrator = new ShellIntegrator(node.getDoubleProperty("temperature"),
                                                      node.getDoubleProperty("friction"),
                                                      node.getDoubleProperty("stepSize"));
    try {
        integrator->setConstraintTolerance(node.getDoubleProperty("constraintTolerance", 1e-5));
        integrator->setRandomNumberSeed(node.getIntProperty("randomSeed", 0));
        integrator->setIntegrationForceGroups(node.getIntProperty("integrationForceGroups", 0xFFFFFFFF));
        integrator->setParallelThreshold(node.getIntProperty("parallelThreshold", integrator->getParallelThreshold()));
        integrator->setCoreFriction(node.getDoubleProperty("coreFriction", 0.0));
        integrator->setWallFriction(node.getDoubleProperty("wallFriction", 0.0));
    } catch (...) {
        delete integrator;
        throw;
    }
    return integrator;
}

} // namespace OmmCoreShell
