// The CalcShellForceKernel of the Reference and CPU platforms: stretch, bend, core and walls (the wca
// kind is ReferenceShellWca.cpp).
#include "ReferenceShellKernels.h"
#include "openmm/OpenMMException.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/reference/ReferencePlatform.h"
#include <algorithm>
#include <cmath>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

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

void ReferenceCalcShellForceKernel::initialize(const System& system, const ShellForce& force) {
    owner = &force;
    kind = force.getKindIndex();
    plasticity = force.getPlasticityIndex();
    per = force.getParticlesPerTerm();
    numParticles = system.getNumParticles();
    atoms = force.getParticles();
    for (int p : atoms)
        if (p < 0 || p >= numParticles)
            throw OpenMMException("ShellForce '" + force.getName() + "': particle index " + to_string(p) +
                                  " out of range [0, " + to_string(numParticles) + ")");
    names.clear();
    for (int i = 0; i < force.getNumGlobalParameters(); i++)
        names.push_back(force.getGlobalParameterName(i));
    copyRestValues();
    if (kind == ShellForce::Wca)
        setUpWca();
}

void ReferenceCalcShellForceKernel::copyRestValues() {
    rest = owner->getRestValues();
    listBuilt = false;  // wca: the sigmas may have changed
    cos0.resize(rest.size());
    sin0.resize(rest.size());
    if (kind == ShellForce::Bend)
        for (size_t i = 0; i < rest.size(); i++) {
            cos0[i] = std::cos(rest[i]);
            sin0[i] = std::sin(rest[i]);
        }
}

void ReferenceCalcShellForceKernel::copyParametersToContext(ContextImpl& context, const ShellForce& force) {
    if (force.getParticles() != atoms)
        throw OpenMMException("ShellForce::updateParametersInContext: the terms or their particles changed; "
                              "only rest values can be updated");
    copyRestValues();
}

void ReferenceCalcShellForceKernel::setUpThreads(ContextImpl& context) {
    // The CPU platform's "Threads"; on the Reference platform the force's setNumThreads (0: 1 thread).
    const Platform& platform = context.getPlatform();
    int n = platform.getName() == "CPU" ? std::stoi(platform.getPropertyValue(context.getOwner(), "Threads"))
                                        : std::max(1, owner->getNumThreads());
    const int nTerms = (int) rest.size();
    if (nTerms < owner->getParallelThreshold())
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

double ReferenceCalcShellForceKernel::evaluate(const Vec3* x, Vec3* f, int begin, int end, const double* p) const {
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

double ReferenceCalcShellForceKernel::execute(ContextImpl& context, bool includeForces, bool includeEnergy) {
    auto* data = reinterpret_cast<ReferencePlatform::PlatformData*>(context.getPlatformData());
    const Vec3* x = data->positions->data();
    if (includeForces)
        return compute(context, x, data->forces->data(), false);
    scratch.resize(numParticles);
    return compute(context, x, scratch.data(), true);
}

double ReferenceCalcShellForceKernel::compute(ContextImpl& context, const Vec3* x, Vec3* f, bool store) {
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
