#include "ShellForce.h"
#include "ShellForceImpl.h"
#include "openmm/OpenMMException.h"
#include "openmm/Platform.h"
#include "openmm/reference/ReferencePlatform.h"
#include <algorithm>
#include <cmath>
#include <thread>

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
// ShellForceImpl

namespace {

const double WCA_RANGE = std::pow(2.0, 1.0 / 6.0);  // the same double as the package's 2.0 ** (1/6)

inline double wca(double d, double eps, double sigma, double& dEdd) {
    double inv = sigma / d, s2 = inv * inv, s6 = s2 * s2 * s2;
    dEdd = -24.0 * eps * s6 * (2.0 * s6 - 1.0) / d;
    return eps * (4.0 * s6 * (s6 - 1.0) + 1.0);
}

// atan(t) for |t| <= 1/8: sum over k = 0..8 of (-1)^k t^(2k+1) / (2k+1), evaluated by Estrin's scheme
// in t^2 (a short dependency chain); the first term left out, t^19/19, is below 1e-18 |t|.
inline double smallAtan(double t) {
    const double z = t * t, z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
    // (multiplications by the reciprocals: a division by a constant is not turned into one)
    const double p01 = 1.0 - z * (1.0 / 3), p23 = 1.0 / 5 - z * (1.0 / 7);
    const double p45 = 1.0 / 9 - z * (1.0 / 11), p67 = 1.0 / 13 - z * (1.0 / 15);
    const double q0 = p01 + z2 * p23, q1 = p45 + z2 * p67;
    return t * ((q0 + z4 * q1) + z8 * (1.0 / 17));
}

// atan2(sy, sx) for sx > 0, every sy: Cephes' atan (S. L. Moshier), the argument reduced to
// |x| <= 0.66 with tan(3 pi/8) and pi/4 (the reduction done on the pair, one division), then
// x + x z P(z)/Q(z), z = x^2, a rational of degree 4/5: within 1 ulp of the correctly rounded value
// (checked against numpy's arctan over 1e-12 to 1e6), and several times cheaper than atan2.
inline double atanPair(double sy, double sx) {
    const double T3P8 = 2.41421356237309504880, MOREBITS = 6.123233995736765886130e-17;
    const double ay = std::fabs(sy);
    const bool big = ay > T3P8 * sx, mid = !big && ay > 0.66 * sx;
    const double x = big ? -sx / ay : (mid ? (ay - sx) / (ay + sx) : ay / sx);
    const double y0 = big ? 1.57079632679489661923 : (mid ? 0.78539816339744830962 : 0.0);
    const double more = big ? MOREBITS : (mid ? 0.5 * MOREBITS : 0.0);
    const double z = x * x;
    const double p = (((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z -
                       7.500855792314704667340e1) * z - 1.228866684490136173410e2) * z -
                     6.485021904942025371773e1;
    const double q = ((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z +
                       4.328810604912902668951e2) * z + 4.853903996359136964868e2) * z +
                     1.945506571482613964425e2;
    return std::copysign(y0 + ((x * (z * p / q) + x) + more), sy);
}

template <int PLASTICITY>
inline double bendEnergy(double d, double kb, double dy, double& dEdd) {
    double e = 0.5 * d * d, de = d;
    const double sign = d > 0 ? 1.0 : -1.0, beyond = std::fabs(d) - dy;
    if (PLASTICITY == ShellForce::Softening) {
        if (beyond > 0) {
            e -= 0.25 * beyond * beyond;
            de -= 0.5 * beyond * sign;
        }
    } else if (PLASTICITY == ShellForce::PermanentSet) {
        if (beyond > 0) {
            e -= 0.5 * beyond * beyond;
            de -= beyond * sign;
        }
    } else if (PLASTICITY == ShellForce::TorqueHalved) {
        if (beyond >= 0) {  // step(|d| - dy), as the Custom expression
            e = 0.25 * (d * d + dy * dy);
            de = 0.5 * d;
        }
    }
    dEdd = kb * de;
    return kb * e;
}

// Angles are done in blocks: first the geometry of every angle of the block into short arrays, then
// the angle differences (a series below 7 degrees from the rest angle, vectorised by the compiler;
// atanPair beyond, atan2 only beyond 90 degrees), then the energies and forces.  Each angle's
// arithmetic is the same as one loop over angles would do, in the same order of the sums; split this
// way the long dependency chain of one angle (cross product, sqrt, division, series, force) no longer
// limits the throughput.
template <int PLASTICITY>
double bendRange(const Vec3* x, Vec3* f, int begin, int end, const int* a, const double* cos0, const double* sin0,
                 double kb, double dy) {
    const int B = 128;
    alignas(64) double ux[B], uy[B], uz[B], wx[B], wy[B], wz[B], uu[B], ww[B], cn[B], sy[B], sx[B], d[B];
    double energy = 0;
    for (int b0 = begin; b0 < end; b0 += B) {
        const int m = std::min(B, end - b0);
        for (int k = 0; k < m; k++) {
            const int i = b0 + k, ia = a[3 * i], ib = a[3 * i + 1], ic = a[3 * i + 2];
            const Vec3 u = x[ia] - x[ib], w = x[ic] - x[ib];
            ux[k] = u[0], uy[k] = u[1], uz[k] = u[2];
            wx[k] = w[0], wy[k] = w[1], wz[k] = w[2];
        }
        for (int k = 0; k < m; k++) {
            const double cx = uy[k] * wz[k] - uz[k] * wy[k], cy = uz[k] * wx[k] - ux[k] * wz[k],
                         cz = ux[k] * wy[k] - uy[k] * wx[k];
            const double c = std::sqrt(cx * cx + cy * cy + cz * cz), uw = ux[k] * wx[k] + uy[k] * wy[k] + uz[k] * wz[k];
            uu[k] = ux[k] * ux[k] + uy[k] * uy[k] + uz[k] * uz[k];
            ww[k] = wx[k] * wx[k] + wy[k] * wy[k] + wz[k] * wz[k];
            cn[k] = c;
            // theta = atan2(|u x w|, u.w); d = theta - theta0 = atan2 of the pair rotated by -theta0 (both
            // scaled by |u||w|), which keeps d exact near straight angles.
            sy[k] = c * cos0[b0 + k] - uw * sin0[b0 + k];
            sx[k] = uw * cos0[b0 + k] + c * sin0[b0 + k];
        }
        for (int k = 0; k < m; k++)
            d[k] = smallAtan(sy[k] / sx[k]);
        for (int k = 0; k < m; k++)  // beyond 7 degrees from the rest angle
            if (!(sx[k] > 0 && std::fabs(sy[k]) <= 0.125 * sx[k]))
                d[k] = sx[k] > 0 ? atanPair(sy[k], sx[k]) : std::atan2(sy[k], sx[k]);
        for (int k = 0; k < m; k++) {
            double de;
            energy += bendEnergy<PLASTICITY>(d[k], kb, dy, de);
            if (cn[k] > 0) {
                // -dtheta/dx_a = (c x u) / (|u|^2 |c|), -dtheta/dx_c = (w x c) / (|w|^2 |c|): exact down
                // to |c| = 0, where the direction of the torque is undefined and the force is left at 0.
                const int i = b0 + k, ia = a[3 * i], ib = a[3 * i + 1], ic = a[3 * i + 2];
                const Vec3 u(ux[k], uy[k], uz[k]), w(wx[k], wy[k], wz[k]);
                const Vec3 c = u.cross(w);
                const double g = de / (uu[k] * ww[k] * cn[k]);
                const Vec3 fa = c.cross(u) * (g * ww[k]);
                const Vec3 fc = w.cross(c) * (g * uu[k]);
                f[ia] += fa;
                f[ic] += fc;
                f[ib] -= fa + fc;
            }
        }
    }
    return energy;
}

} // namespace

ShellForceImpl::ShellForceImpl(const ShellForce& owner)
    : CustomCPPForceImpl(owner), owner(owner), kind(owner.getKindIndex()), plasticity(owner.getPlasticityIndex()),
      per(owner.getParticlesPerTerm()) {}

void ShellForceImpl::initialize(ContextImpl& context) {
    CustomCPPForceImpl::initialize(context);
    const string& platform = context.getPlatform().getName();
    direct = platform == "Reference" || platform == "CPU";
    numParticles = context.getSystem().getNumParticles();
    atoms = owner.getParticles();
    for (int p : atoms)
        if (p < 0 || p >= numParticles)
            throw OpenMMException("ShellForce '" + owner.getName() + "': particle index " + to_string(p) +
                                  " out of range [0, " + to_string(numParticles) + ")");
    names.clear();
    for (int i = 0; i < owner.getNumGlobalParameters(); i++)
        names.push_back(owner.getGlobalParameterName(i));
    copyRestValues();
    if (kind == ShellForce::Wca)
        setUpWca();
}

void ShellForceImpl::copyRestValues() {
    rest = owner.getRestValues();
    listBuilt = false;  // wca: the sigmas may have changed
    cos0.resize(rest.size());
    sin0.resize(rest.size());
    if (kind == ShellForce::Bend)
        for (size_t i = 0; i < rest.size(); i++) {
            cos0[i] = std::cos(rest[i]);
            sin0[i] = std::sin(rest[i]);
        }
}

map<string, double> ShellForceImpl::getDefaultParameters() {
    map<string, double> out;
    for (int i = 0; i < owner.getNumGlobalParameters(); i++)
        out[owner.getGlobalParameterName(i)] = owner.getGlobalParameterDefaultValue(i);
    return out;
}

vector<pair<int, int>> ShellForceImpl::getBondedParticles() const {
    vector<pair<int, int>> out;
    if (kind == ShellForce::Stretch) {
        const vector<int>& p = owner.getParticles();
        for (size_t i = 0; i + 1 < p.size(); i += 2)
            out.emplace_back(p[i], p[i + 1]);
    }
    return out;
}

void ShellForceImpl::updateParametersInContext(ContextImpl& context) {
    if (owner.getParticles() != atoms)
        throw OpenMMException("ShellForce::updateParametersInContext: the terms or their particles changed; "
                              "only rest values can be updated");
    copyRestValues();
    context.systemChanged();
}

void ShellForceImpl::setUpThreads(ContextImpl& context) {
    int n;
    const Platform& platform = context.getPlatform();
    if (platform.getName() == "CPU")
        n = std::stoi(platform.getPropertyValue(context.getOwner(), "Threads"));
    else if (owner.getNumThreads() > 0)
        n = owner.getNumThreads();
    else if (platform.getName() == "Reference")
        n = 1;
    else
        n = std::max(1u, std::thread::hardware_concurrency());
    const int nTerms = (int) rest.size();
    if (nTerms < owner.getParallelThreshold())
        n = 1;
    threads = std::max(1, n);
    pool.reset();
    buffers.clear();
    if (threads == 1)
        return;
    pool = SpinPool::of(&context, threads);
    termBegin.resize(threads + 1);
    partBegin.resize(threads + 1);
    for (int t = 0; t <= threads; t++) {
        termBegin[t] = (int) ((long long) nTerms * t / threads);
        partBegin[t] = (int) ((long long) numParticles * t / threads);
    }
    lo.assign(threads, numParticles);
    hi.assign(threads, -1);
    for (int t = 0; t < threads; t++)
        for (int k = per * termBegin[t]; k < per * termBegin[t + 1]; k++) {
            lo[t] = std::min(lo[t], atoms[k]);
            hi[t] = std::max(hi[t], atoms[k]);
        }
    threadEnergy.assign(threads, 0.0);
    threadStale.assign(threads, 0);
    if (kind == ShellForce::Wca)  // writes each particle's force from one thread: no buffers
        return;
    buffers.assign(threads, vector<Vec3>(numParticles));
}

double ShellForceImpl::evaluate(const Vec3* x, Vec3* f, int begin, int end, const double* p) const {
    const int* a = atoms.data();
    double energy = 0;
    switch (kind) {
    case ShellForce::Stretch: {
        const double ks = p[0];
        const double* r0 = rest.data();
        for (int i = begin; i < end; i++) {
            const int i0 = a[2 * i], i1 = a[2 * i + 1];
            const Vec3 d = x[i1] - x[i0];
            const double r = std::sqrt(d.dot(d)), dr = r - r0[i];
            energy += 0.5 * ks * dr * dr;
            const Vec3 g = d * (ks * dr / r);
            f[i0] += g;
            f[i1] -= g;
        }
        break;
    }
    case ShellForce::Bend: {
        const double kb = p[0], dy = plasticity == ShellForce::None ? 0.0 : p[1];
        const double *c0 = cos0.data(), *s0 = sin0.data();
        switch (plasticity) {
        case ShellForce::None: energy = bendRange<ShellForce::None>(x, f, begin, end, a, c0, s0, kb, dy); break;
        case ShellForce::Softening:
            energy = bendRange<ShellForce::Softening>(x, f, begin, end, a, c0, s0, kb, dy);
            break;
        case ShellForce::PermanentSet:
            energy = bendRange<ShellForce::PermanentSet>(x, f, begin, end, a, c0, s0, kb, dy);
            break;
        default: energy = bendRange<ShellForce::TorqueHalved>(x, f, begin, end, a, c0, s0, kb, dy);
        }
        break;
    }
    case ShellForce::Core: {
        const double R = p[0], eps = p[1], sigma = p[2], range = WCA_RANGE * sigma, reach = R + range;
        for (int i = begin; i < end; i++) {
            const int k = a[i];
            const double rho2 = x[k][0] * x[k][0] + x[k][1] * x[k][1];
            if (rho2 > reach * reach)
                continue;
            const double rho = std::sqrt(rho2), d = rho - R;
            if (d > range)
                continue;
            double dEdd;
            energy += wca(d, eps, sigma, dEdd);
            f[k][0] -= dEdd * x[k][0] / rho;
            f[k][1] -= dEdd * x[k][1] / rho;
        }
        break;
    }
    default: {  // walls
        const double zw = p[0], eps = p[1], sigma = p[2], range = WCA_RANGE * sigma;
        const double sign = kind == ShellForce::WallFixed ? 1.0 : -1.0;
        for (int i = begin; i < end; i++) {
            const int k = a[i];
            const double d = sign * (x[k][2] - zw);
            if (d > range)
                continue;
            double dEdd;
            energy += wca(d, eps, sigma, dEdd);
            f[k][2] -= sign * dEdd;
        }
    }
    }
    return energy;
}

double ShellForceImpl::calcForcesAndEnergy(ContextImpl& context, bool includeForces, bool includeEnergy,
                                           int groups) {
    if (!direct)
        return CustomCPPForceImpl::calcForcesAndEnergy(context, includeForces, includeEnergy, groups);
    if ((groups & (1 << owner.getForceGroup())) == 0)
        return 0.0;
    auto* data = reinterpret_cast<ReferencePlatform::PlatformData*>(context.getPlatformData());
    const Vec3* x = data->positions->data();
    if (includeForces)
        return compute(context, x, data->forces->data(), false);
    scratch.resize(numParticles);
    return compute(context, x, scratch.data(), true);
}

double ShellForceImpl::computeForce(ContextImpl& context, const vector<Vec3>& positions, vector<Vec3>& forces) {
    return compute(context, positions.data(), forces.data(), true);
}

double ShellForceImpl::compute(ContextImpl& context, const Vec3* x, Vec3* f, bool store) {
    if (kind == ShellForce::Wca)
        return computeWca(context, x, f, store);
    if (threads == 0)
        setUpThreads(context);
    double p[3] = {0, 0, 0};
    for (size_t i = 0; i < names.size(); i++)
        p[i] = context.getParameter(names[i]);
    const int nTerms = (int) rest.size();
    if (threads == 1) {
        if (store)
            std::fill(f, f + numParticles, Vec3());
        return evaluate(x, f, 0, nTerms, p);
    }
    pool->run([&](int t) {
        Vec3* b = buffers[t].data();
        for (int k = lo[t]; k <= hi[t]; k++)
            b[k] = Vec3();
        threadEnergy[t] = evaluate(x, b, termBegin[t], termBegin[t + 1], p);
    });
    pool->run([&](int t) {
        for (int k = partBegin[t]; k < partBegin[t + 1]; k++) {
            Vec3 s;
            for (int u = 0; u < threads; u++)
                if (k >= lo[u] && k <= hi[u])
                    s += buffers[u][k];
            if (store)
                f[k] = s;
            else
                f[k] += s;
        }
    });
    double energy = 0;
    for (int t = 0; t < threads; t++)
        energy += threadEnergy[t];
    return energy;
}

} // namespace OmmCoreShell
