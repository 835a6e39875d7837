#include "ShellForce.h"
#include "internal/ShellForceImpl.h"
#include "ShellKernels.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/OpenMMException.h"
#include <algorithm>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

// ---------------------------------------------------------------------------------------------
// ShellForce

const vector<string>& ShellForce::kindNames() {
    static const vector<string> names = {"stretch", "bend", "core", "wall_fixed", "wall_moving", "wca"};
    return names;
}

const vector<string>& ShellForce::plasticityNames() {
    static const vector<string> names = {"none", "softening", "permanent_set", "torque_halved"};
    return names;
}

static int indexOf(const vector<string>& names, const string& name, const char* what) {
    for (size_t i = 0; i < names.size(); i++)
        if (names[i] == name)
            return (int) i;
    string known;
    for (auto& n : names)
        known += (known.empty() ? "" : ", ") + n;
    throw OpenMMException("ShellForce: unknown " + string(what) + " '" + name + "' (known: " + known + ")");
}

ShellForce::ShellForce(const string& kindName, const string& plasticityName) : numThreads(0) {
    kind = indexOf(kindNames(), kindName, "kind");
    plasticity = indexOf(plasticityNames(), plasticityName, "plasticity");
    parallelThreshold = kind == Bend ? 4096 : kind == Stretch ? 16384 : kind == Wca ? 2048 : 65536;
    if (kind != Bend && plasticity != None)
        throw OpenMMException("ShellForce: plasticity applies to the bend kind only");
    switch (kind) {
    case Stretch: paramNames = {"shell_ks"}; break;
    case Bend:
        paramNames = {"shell_kb"};
        if (plasticity != None)
            paramNames.push_back("shell_yield");
        break;
    case Core: paramNames = {"core_radius", "core_eps", "core_sigma"}; break;
    case WallFixed: paramNames = {"wall_fixed_z", "wall_eps", "wall_sigma"}; break;
    case Wca: paramNames = {"wca_eps"}; break;
    default: paramNames = {"wall_moving_z", "wall_eps", "wall_sigma"};
    }
    paramDefaults.assign(paramNames.size(), 0.0);
}

const string& ShellForce::getKind() const { return kindNames()[kind]; }

const string& ShellForce::getPlasticity() const { return plasticityNames()[plasticity]; }

int ShellForce::getParticlesPerTerm() const { return kind == Stretch ? 2 : kind == Bend ? 3 : 1; }

int ShellForce::addTerm(const vector<int>& p, double restValue) {
    if ((int) p.size() != getParticlesPerTerm())
        throw OpenMMException("ShellForce::addTerm: a " + getKind() + " term has " +
                              to_string(getParticlesPerTerm()) + " particles, got " + to_string(p.size()));
    particles.insert(particles.end(), p.begin(), p.end());
    rest.push_back(restValue);
    return (int) rest.size() - 1;
}

void ShellForce::addTerms(const vector<int>& p, const vector<double>& restValues) {
    if (p.size() != restValues.size() * getParticlesPerTerm())
        throw OpenMMException("ShellForce::addTerms: " + to_string(restValues.size()) + " " + getKind() +
                              " terms need " + to_string(restValues.size() * getParticlesPerTerm()) +
                              " particles, got " + to_string(p.size()));
    particles.insert(particles.end(), p.begin(), p.end());
    rest.insert(rest.end(), restValues.begin(), restValues.end());
}

void ShellForce::addExclusions(const vector<int>& pairs) {
    if (kind != Wca)
        throw OpenMMException("ShellForce::addExclusions: only a wca force has exclusions, not a " + getKind());
    if (pairs.size() % 2 != 0)
        throw OpenMMException("ShellForce::addExclusions: pairs come two particles each, got " +
                              to_string(pairs.size()) + " particles");
    exclusions.insert(exclusions.end(), pairs.begin(), pairs.end());
}

void ShellForce::setSkin(double value) {
    if (!(value > 0))
        throw OpenMMException("ShellForce::setSkin: the skin must be positive, got " + to_string(value));
    skin = value;
}

static void checkIndex(int index, int n, const char* what) {
    if (index < 0 || index >= n)
        throw OpenMMException(string("ShellForce: ") + what + " index " + to_string(index) + " out of range [0, " +
                              to_string(n) + ")");
}

vector<int> ShellForce::getTermParticles(int index) const {
    checkIndex(index, getNumTerms(), "term");
    int per = getParticlesPerTerm();
    return vector<int>(particles.begin() + per * index, particles.begin() + per * (index + 1));
}

double ShellForce::getRestValue(int index) const {
    checkIndex(index, getNumTerms(), "term");
    return rest[index];
}

void ShellForce::setRestValue(int index, double value) {
    checkIndex(index, getNumTerms(), "term");
    rest[index] = value;
}

void ShellForce::setRestValues(const vector<double>& values) {
    if (values.size() != rest.size())
        throw OpenMMException("ShellForce::setRestValues: expected " + to_string(rest.size()) + " values, got " +
                              to_string(values.size()));
    rest = values;
}

const string& ShellForce::getGlobalParameterName(int index) const {
    checkIndex(index, getNumGlobalParameters(), "global parameter");
    return paramNames[index];
}

double ShellForce::getGlobalParameterDefaultValue(int index) const {
    checkIndex(index, getNumGlobalParameters(), "global parameter");
    return paramDefaults[index];
}

void ShellForce::setGlobalParameterDefaultValue(int index, double value) {
    checkIndex(index, getNumGlobalParameters(), "global parameter");
    paramDefaults[index] = value;
}

void ShellForce::setParameterDefault(const string& name, double value) {
    for (size_t i = 0; i < paramNames.size(); i++)
        if (paramNames[i] == name) {
            paramDefaults[i] = value;
            return;
        }
    throw OpenMMException("ShellForce: a " + getKind() + " force has no global parameter '" + name + "'");
}

void ShellForce::setNumThreads(int n) {
    if (n < 0)
        throw OpenMMException("ShellForce::setNumThreads: the thread count must be >= 0");
    numThreads = n;
}

void ShellForce::setParallelThreshold(int n) {
    if (n < 0)
        throw OpenMMException("ShellForce::setParallelThreshold: the threshold must be >= 0");
    parallelThreshold = n;
}

void ShellForce::updateParametersInContext(Context& context) {
    dynamic_cast<ShellForceImpl&>(getImplInContext(context)).updateParametersInContext(getContextImpl(context));
}

ForceImpl* ShellForce::createImpl() const { return new ShellForceImpl(*this); }

// ---------------------------------------------------------------------------------------------
// ShellForceImpl: the platform's CalcShellForceKernel does the work.

void ShellForceImpl::initialize(ContextImpl& context) {
    kernel = context.getPlatform().createKernel(CalcShellForceKernel::Name(), context);
    kernel.getAs<CalcShellForceKernel>().initialize(context.getSystem(), owner);
}

double ShellForceImpl::calcForcesAndEnergy(ContextImpl& context, bool includeForces, bool includeEnergy, int groups) {
    if ((groups & (1 << owner.getForceGroup())) == 0)
        return 0.0;
    return kernel.getAs<CalcShellForceKernel>().execute(context, includeForces, includeEnergy);
}

vector<string> ShellForceImpl::getKernelNames() { return {CalcShellForceKernel::Name()}; }

map<string, double> ShellForceImpl::getDefaultParameters() {
    map<string, double> out;
    for (int i = 0; i < owner.getNumGlobalParameters(); i++)
        out[owner.getGlobalParameterName(i)] = owner.getGlobalParameterDefaultValue(i);
    return out;
}

vector<pair<int, int>> ShellForceImpl::getBondedParticles() const {
    vector<pair<int, int>> out;
    if (owner.getKindIndex() == ShellForce::Stretch) {
        const vector<int>& p = owner.getParticles();
        for (size_t i = 0; i + 1 < p.size(); i += 2)
            out.emplace_back(p[i], p[i + 1]);
    }
    return out;
}

void ShellForceImpl::updateParametersInContext(ContextImpl& context) {
    kernel.getAs<CalcShellForceKernel>().copyParametersToContext(context, owner);
    context.systemChanged();
}

} // namespace OmmCoreShell
