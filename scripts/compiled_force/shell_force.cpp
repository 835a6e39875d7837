// Prototype: the shell's bonded and external terms as one compiled OpenMM force per term.
//
// Not part of the package: scripts/compiled_force.py builds this against the headers and
// libraries of the openmm pip wheel and adds the forces to a System through ctypes, to measure
// what a compiled force would give against the Custom forces of omm_coreshell.build.
//
// Energies (reduced units), the same as omm_coreshell.build:
//   stretch (kind 0): E = ks/2 (r - r0)^2 per bond
//   bend    (kind 1): d = theta - theta0, E = kb (d^2/2 - soft * max(0, |d| - d_y)^2 / 4)
//   core    (kind 2): WCA on d = sqrt(x^2 + y^2) - R_in
//   wall    (kind 3 fixed: d = z - z_w; kind 4 moving: d = z_w - z): WCA on d
// WCA: E = eps (4 s6 (s6 - 1) + 1), s6 = (sigma/d)^6, for d < 2^(1/6) sigma.
// Stiffnesses and wall positions are global parameters of the Context with the package's names.
#include "openmm/Force.h"
#include "openmm/OpenMMException.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/internal/CustomCPPForceImpl.h"
#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

using namespace OpenMM;

namespace {

const double WCA_RANGE = 1.122462048309373;  // 2^(1/6)

class ShellTerm : public Force {
public:
    int kind;
    std::vector<int> atoms;       // 2 per bond, 3 per angle, 1 per particle
    std::vector<double> rest;     // r0 or theta0 per term
    std::vector<std::pair<std::string, double>> params;  // global parameters and defaults
    bool soft;
    ShellTerm(int kind, std::vector<int> atoms, std::vector<double> rest,
              std::vector<std::pair<std::string, double>> params, bool soft)
        : kind(kind), atoms(std::move(atoms)), rest(std::move(rest)), params(std::move(params)), soft(soft) {}
    bool usesPeriodicBoundaryConditions() const override { return false; }
protected:
    ForceImpl* createImpl() const override;
};

inline double wca(double d, double eps, double sigma, double& dEdd) {
    if (d >= WCA_RANGE * sigma) { dEdd = 0; return 0; }
    double inv = sigma / d, s2 = inv * inv, s6 = s2 * s2 * s2;
    dEdd = -24.0 * eps * s6 * (2.0 * s6 - 1.0) / d;
    return eps * (4.0 * s6 * (s6 - 1.0) + 1.0);
}

// atan(t) for |t| <= 1/4: sum over k = 0..14 of (-1)^k t^(2k+1) / (2k+1); the first term left out is below 1e-18 |t|.
inline double small_atan(double t) {
    static const double c[15] = {1.0, -1.0 / 3, 1.0 / 5, -1.0 / 7, 1.0 / 9, -1.0 / 11, 1.0 / 13, -1.0 / 15, 1.0 / 17,
                                 -1.0 / 19, 1.0 / 21, -1.0 / 23, 1.0 / 25, -1.0 / 27, 1.0 / 29};
    const double t2 = t * t;
    double p = c[14];
    for (int k = 13; k >= 0; k--) p = c[k] + t2 * p;
    return t * p;
}

class ShellTermImpl : public CustomCPPForceImpl {
public:
    explicit ShellTermImpl(const ShellTerm& owner) : CustomCPPForceImpl(owner), owner(owner) {
        for (double t0 : owner.rest) {
            cos0.push_back(std::cos(t0));
            sin0.push_back(std::sin(t0));
        }
    }
    const ShellTerm& getOwner() const override { return owner; }
    std::map<std::string, double> getDefaultParameters() override {
        std::map<std::string, double> out;
        for (auto& p : owner.params) out[p.first] = p.second;
        return out;
    }
    std::vector<std::pair<int, int>> getBondedParticles() const override {
        std::vector<std::pair<int, int>> out;
        if (owner.kind == 0)
            for (size_t i = 0; i < owner.rest.size(); i++) out.emplace_back(owner.atoms[2 * i], owner.atoms[2 * i + 1]);
        return out;
    }
    double computeForce(ContextImpl& context, const std::vector<Vec3>& x, std::vector<Vec3>& f) override {
        std::vector<double> p;
        for (auto& q : owner.params) p.push_back(context.getParameter(q.first));
        const int* a = owner.atoms.data();
        const double* r0 = owner.rest.data();
        const size_t n = owner.rest.size();
        double energy = 0;
        std::fill(f.begin(), f.end(), Vec3());  // the kernel reuses the array: store, not accumulate
        switch (owner.kind) {
        case 0: {  // stretch: p = {ks}
            const double ks = p[0];
            for (size_t i = 0; i < n; i++) {
                const int i0 = a[2 * i], i1 = a[2 * i + 1];
                Vec3 d = x[i1] - x[i0];
                double r = std::sqrt(d.dot(d)), dr = r - r0[i];
                energy += 0.5 * ks * dr * dr;
                Vec3 g = d * (ks * dr / r);
                f[i0] += g;
                f[i1] -= g;
            }
            break;
        }
        case 1: {  // bend: p = {kb, yield}
            const double kb = p[0], dy = owner.soft ? p[1] : 0.0;
            for (size_t i = 0; i < n; i++) {
                const int ia = a[3 * i], ib = a[3 * i + 1], ic = a[3 * i + 2];
                Vec3 u = x[ia] - x[ib], w = x[ic] - x[ib];
                double uu = u.dot(u), ww = w.dot(w), uw = u.dot(w);
                Vec3 c = u.cross(w);
                double cn = std::sqrt(c.dot(c));
                // d = theta - theta0 = atan2(sin(theta - theta0), cos(theta - theta0)), both scaled by |u||w|
                double sy = cn * cos0[i] - uw * sin0[i], sx = uw * cos0[i] + cn * sin0[i];
                double d = (sx > 0 && std::fabs(sy) <= 0.25 * sx) ? small_atan(sy / sx) : std::atan2(sy, sx);
                double e = 0.5 * d * d, de = d;
                if (owner.soft) {
                    double beyond = std::fabs(d) - dy;
                    if (beyond > 0) {
                        e -= 0.25 * beyond * beyond;
                        de -= 0.5 * beyond * (d > 0 ? 1.0 : -1.0);
                    }
                }
                energy += kb * e;
                de *= kb;
                if (cn < 1e-6) cn = 1e-6;  // as OpenMM's angle forces
                Vec3 fa = (w - u * (uw / uu)) * (de / cn);
                Vec3 fc = (u - w * (uw / ww)) * (de / cn);
                f[ia] += fa;
                f[ic] += fc;
                f[ib] -= fa + fc;
            }
            break;
        }
        case 2: {  // core: p = {R_in, eps, sigma}
            const double R = p[0], eps = p[1], sigma = p[2], reach = R + WCA_RANGE * sigma;
            for (size_t i = 0; i < n; i++) {
                const int k = a[i];
                double rho2 = x[k][0] * x[k][0] + x[k][1] * x[k][1];
                if (rho2 >= reach * reach) continue;
                double rho = std::sqrt(rho2), dEdd;
                energy += wca(rho - R, eps, sigma, dEdd);
                f[k][0] -= dEdd * x[k][0] / rho;
                f[k][1] -= dEdd * x[k][1] / rho;
            }
            break;
        }
        default: {  // walls: p = {z_w, eps, sigma}
            const double zw = p[0], eps = p[1], sigma = p[2], sign = owner.kind == 3 ? 1.0 : -1.0;
            for (size_t i = 0; i < n; i++) {
                const int k = a[i];
                double d = sign * (x[k][2] - zw), dEdd;
                if (d >= WCA_RANGE * sigma) continue;
                energy += wca(d, eps, sigma, dEdd);
                f[k][2] -= sign * dEdd;
            }
        }
        }
        return energy;
    }
private:
    const ShellTerm& owner;
    std::vector<double> cos0, sin0;  // of each rest angle
};

ForceImpl* ShellTerm::createImpl() const { return new ShellTermImpl(*this); }

}  // namespace

extern "C" {
// Add one term to the System at `system` (the C++ pointer of an openmm.System); returns its force index.
// names: n_params NUL-separated parameter names; values: their defaults.
int shell_add_term(void* system, int kind, int n_terms, const int* atoms, const double* rest,
                   int n_params, const char* names, const double* values, int soft, int group, const char* label) {
    int per = kind == 0 ? 2 : kind == 1 ? 3 : 1;
    std::vector<std::pair<std::string, double>> params;
    const char* s = names;
    for (int i = 0; i < n_params; i++) {
        params.emplace_back(std::string(s), values[i]);
        s += params.back().first.size() + 1;
    }
    auto* force = new ShellTerm(kind, std::vector<int>(atoms, atoms + per * n_terms),
                                std::vector<double>(rest, rest + n_terms), params, soft != 0);
    force->setForceGroup(group);
    force->setName(label);
    return static_cast<System*>(system)->addForce(force);
}
}
