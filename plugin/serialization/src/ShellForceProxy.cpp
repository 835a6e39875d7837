// XML serialization of ShellForce: the type "OmmCoreShellForce".
#include "ShellForceProxy.h"
#include "ShellForce.h"
#include "openmm/OpenMMException.h"
#include "openmm/serialization/SerializationNode.h"

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

ShellForceProxy::ShellForceProxy() : SerializationProxy("OmmCoreShellForce") {}

void ShellForceProxy::serialize(const void* object, SerializationNode& node) const {
    const ShellForce& force = *reinterpret_cast<const ShellForce*>(object);
    node.setIntProperty("version", 1);
    node.setStringProperty("kind", force.getKind());
    node.setStringProperty("plasticity", force.getPlasticity());
    node.setIntProperty("forceGroup", force.getForceGroup());
    node.setStringProperty("name", force.getName());
    node.setIntProperty("threads", force.getNumThreads());
    node.setIntProperty("parallelThreshold", force.getParallelThreshold());
    SerializationNode& params = node.createChildNode("GlobalParameters");
    for (int i = 0; i < force.getNumGlobalParameters(); i++)
        params.createChildNode("Parameter")
            .setStringProperty("name", force.getGlobalParameterName(i))
            .setDoubleProperty("default", force.getGlobalParameterDefaultValue(i));
    SerializationNode& terms = node.createChildNode("Terms");
    const int per = force.getParticlesPerTerm();
    static const char* keys[3] = {"p1", "p2", "p3"};
    const vector<int>& p = force.getParticles();
    const vector<double>& r = force.getRestValues();
    for (int i = 0; i < force.getNumTerms(); i++) {
        SerializationNode& term = terms.createChildNode("Term");
        for (int k = 0; k < per; k++)
            term.setIntProperty(keys[k], p[per * i + k]);
        term.setDoubleProperty("rest", r[i]);
    }
    if (force.getKindIndex() == ShellForce::Wca) {
        node.setDoubleProperty("skin", force.getSkin());
        SerializationNode& excl = node.createChildNode("Exclusions");
        const vector<int>& e = force.getExclusions();
        for (size_t k = 0; k + 1 < e.size(); k += 2)
            excl.createChildNode("Exclusion").setIntProperty("p1", e[k]).setIntProperty("p2", e[k + 1]);
    }
}

void* ShellForceProxy::deserialize(const SerializationNode& node) const {
    if (node.getIntProperty("version") != 1)
        throw OpenMMException("OmmCoreShellForce: unsupported version " + to_string(node.getIntProperty("version")));
    ShellForce* force = new ShellForce(node.getStringProperty("kind"), node.getStringProperty("plasticity"));
    try {
        force->setForceGroup(node.getIntProperty("forceGroup", 0));
        force->setName(node.getStringProperty("name", force->getName()));
        force->setNumThreads(node.getIntProperty("threads", 0));
        force->setParallelThreshold(node.getIntProperty("parallelThreshold", force->getParallelThreshold()));
        for (const SerializationNode& p : node.getChildNode("GlobalParameters").getChildren())
            force->setParameterDefault(p.getStringProperty("name"), p.getDoubleProperty("default"));
        const int per = force->getParticlesPerTerm();
        static const char* keys[3] = {"p1", "p2", "p3"};
        const vector<SerializationNode>& terms = node.getChildNode("Terms").getChildren();
        vector<int> particles;
        vector<double> rest;
        particles.reserve(per * terms.size());
        rest.reserve(terms.size());
        for (const SerializationNode& term : terms) {
            for (int k = 0; k < per; k++)
                particles.push_back(term.getIntProperty(keys[k]));
            rest.push_back(term.getDoubleProperty("rest"));
        }
        force->addTerms(particles, rest);
        if (force->getKindIndex() == ShellForce::Wca) {
            force->setSkin(node.getDoubleProperty("skin", force->getSkin()));
            vector<int> pairs;
            for (const SerializationNode& e : node.getChildNode("Exclusions").getChildren()) {
                pairs.push_back(e.getIntProperty("p1"));
                pairs.push_back(e.getIntProperty("p2"));
            }
            force->addExclusions(pairs);
        }
    } catch (...) {
        delete force;
        throw;
    }
    return force;
}

} // namespace OmmCoreShell

