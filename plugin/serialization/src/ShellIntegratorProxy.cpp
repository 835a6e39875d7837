// XML serialization of ShellIntegrator: the type "OmmCoreShellIntegrator", with the fields of
// OpenMM's LangevinMiddleIntegrator proxy and the parallel threshold.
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
    node.setIntProperty("version", 1);
    node.setDoubleProperty("stepSize", integrator.getStepSize());
    node.setDoubleProperty("constraintTolerance", integrator.getConstraintTolerance());
    node.setDoubleProperty("temperature", integrator.getTemperature());
    node.setDoubleProperty("friction", integrator.getFriction());
    node.setIntProperty("randomSeed", integrator.getRandomNumberSeed());
    node.setIntProperty("integrationForceGroups", integrator.getIntegrationForceGroups());
    node.setIntProperty("parallelThreshold", integrator.getParallelThreshold());
}

void* ShellIntegratorProxy::deserialize(const SerializationNode& node) const {
    if (node.getIntProperty("version") != 1)
        throw OpenMMException("OmmCoreShellIntegrator: unsupported version " + to_string(node.getIntProperty("version")));
    ShellIntegrator* integrator = new ShellIntegrator(node.getDoubleProperty("temperature"),
                                                      node.getDoubleProperty("friction"),
                                                      node.getDoubleProperty("stepSize"));
    try {
        integrator->setConstraintTolerance(node.getDoubleProperty("constraintTolerance", 1e-5));
        integrator->setRandomNumberSeed(node.getIntProperty("randomSeed", 0));
        integrator->setIntegrationForceGroups(node.getIntProperty("integrationForceGroups", 0xFFFFFFFF));
        integrator->setParallelThreshold(node.getIntProperty("parallelThreshold", integrator->getParallelThreshold()));
    } catch (...) {
        delete integrator;
        throw;
    }
    return integrator;
}

} // namespace OmmCoreShell
