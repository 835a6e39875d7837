// The wca kind of ReferenceCalcShellForceKernel: WCA between the force's particles, excluded pairs left out, over a
// Verlet list.  Each particle's list holds every neighbour (both directions), so a thread computes
// the forces on its own particles only and writes them straight into the force array: no buffers,
// no reduction, one hand-over per evaluation.  Each pair's energy is counted half from each side.
#include "ReferenceShellKernels.h"
#include "openmm/OpenMMException.h"
#include "openmm/internal/ContextImpl.h"
#include <algorithm>
#include <cmath>

using namespace OpenMM;
using namespace std;

namespace OmmCoreShell {

static const double RANGE2 = 1.2599210498948732;  // (2^(1/6))^2: the WCA's range over sigma, squared

void ReferenceCalcShellForceKernel::setUpWca() {
    const vector<int>& e = owner->getExclusions();
    for (int p : e)
        if (p < 0 || p >= numParticles)
            throw OpenMMException("ShellForce '" + owner->getName() + "': exclusion particle " + to_string(p) +
                                  " out of range [0, " + to_string(numParticles) + ")");
    vector<char> seen(numParticles, 0);
    for (int p : atoms) {
        if (seen[p])
            throw OpenMMException("ShellForce '" + owner->getName() + "': particle " + to_string(p) +
                                  " is in the wca force twice");
        seen[p] = 1;
    }
    exclStart.assign(numParticles + 1, 0);
    for (size_t k = 0; k < e.size(); k++)
        exclStart[e[k] + 1]++;
    for (int i = 0; i < numParticles; i++)
        exclStart[i + 1] += exclStart[i];
    excl.assign(e.size(), 0);
    vector<int> fill(exclStart.begin(), exclStart.end() - 1);
    for (size_t k = 0; k + 1 < e.size(); k += 2) {
        excl[fill[e[k]]++] = e[k + 1];
        excl[fill[e[k + 1]]++] = e[k];
    }
    for (int i = 0; i < numParticles; i++)
        sort(excl.begin() + exclStart[i], excl.begin() + exclStart[i + 1]);
    skin = owner->getSkin();
    listBuilt = false;
}

bool ReferenceCalcShellForceKernel::wcaListStale(const Vec3* x, int begin, int end) const {
    const double limit = 0.25 * skin * skin;  // half the skin, squared
    for (int m = begin; m < end; m++) {
        const Vec3 d = x[atoms[m]] - xBuilt[m];
        if (!(d.dot(d) <= limit))  // NaN counts as moved
            return true;
    }
    return false;
}

void ReferenceCalcShellForceKernel::buildWcaList(const Vec3* x) {
    const int M = (int) atoms.size();
    sigmaOf.assign(numParticles, 0.0);
    double maxSigma = 0;
    for (int m = 0; m < M; m++) {
        sigmaOf[atoms[m]] = rest[m];
        maxSigma = max(maxSigma, rest[m]);
    }
    const double cut = sqrt(RANGE2) * maxSigma + skin, cut2 = cut * cut;
    Vec3 lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (int m = 0; m < M; m++) {
        const Vec3& p = x[atoms[m]];
        for (int k = 0; k < 3; k++) {
            if (!std::isfinite(p[k]))
                throw OpenMMException("ShellForce '" + owner->getName() + "': particle " + to_string(atoms[m]) +
                                      " has a non-finite position (the simulation is unstable)");
            lo[k] = min(lo[k], p[k]);
            hi[k] = max(hi[k], p[k]);
        }
    }
    // Cells at least the cutoff wide; coarser where a few far particles would make the grid huge.
    // (counted in doubles: a shell that is blowing up can be 1e300 wide)
    double cell = cut, dims[3];
    for (;;) {
        for (int k = 0; k < 3; k++)
            dims[k] = M == 0 ? 1 : floor((hi[k] - lo[k]) / cell) + 1;
        if (dims[0] * dims[1] * dims[2] <= 4.0 * M + 1024)
            break;
        cell *= 1.5;
    }
    const int nx = (int) dims[0], ny = (int) dims[1], nz = (int) dims[2];
    auto cellIndex = [&](const Vec3& p, int& cx, int& cy, int& cz) {
        cx = min(nx - 1, (int) ((p[0] - lo[0]) / cell));
        cy = min(ny - 1, (int) ((p[1] - lo[1]) / cell));
        cz = min(nz - 1, (int) ((p[2] - lo[2]) / cell));
        return (cx * ny + cy) * nz + cz;
    };
    const int nCells = nx * ny * nz;
    vector<int> cellStart(nCells + 1, 0), cellOf(M), order(M);
    int cx, cy, cz;
    for (int m = 0; m < M; m++) {
        cellOf[m] = cellIndex(x[atoms[m]], cx, cy, cz);
        cellStart[cellOf[m] + 1]++;
    }
    for (int c = 0; c < nCells; c++)
        cellStart[c + 1] += cellStart[c];
    {
        vector<int> fill(cellStart.begin(), cellStart.end() - 1);
        for (int m = 0; m < M; m++)
            order[fill[cellOf[m]]++] = m;
    }
    nbStart.assign(M + 1, 0);
    nb.clear();
    for (int m = 0; m < M; m++) {
        const int i = atoms[m];
        const Vec3 xi = x[i];
        cellIndex(xi, cx, cy, cz);
        const int* ex = excl.data() + exclStart[i];
        const int nex = exclStart[i + 1] - exclStart[i];
        for (int ix = max(0, cx - 1); ix <= min(nx - 1, cx + 1); ix++)
            for (int iy = max(0, cy - 1); iy <= min(ny - 1, cy + 1); iy++) {
                const int row = (ix * ny + iy) * nz;
                const int zlo = max(0, cz - 1), zhi = min(nz - 1, cz + 1);
                for (int k = cellStart[row + zlo]; k < cellStart[row + zhi + 1]; k++) {
                    const int j = atoms[order[k]];
                    if (j == i)
                        continue;
                    const Vec3 d = xi - x[j];
                    if (d.dot(d) >= cut2)
                        continue;
                    if (std::find(ex, ex + nex, j) != ex + nex)
                        continue;
                    nb.push_back(j);
                }
            }
        nbStart[m + 1] = (int) nb.size();
    }
    xBuilt.resize(M);
    for (int m = 0; m < M; m++)
        xBuilt[m] = x[atoms[m]];
    listBuilt = true;
}

double ReferenceCalcShellForceKernel::wcaRange(const Vec3* x, Vec3* f, int begin, int end, double eps, bool store) const {
    double energy = 0;
    const double* sg = sigmaOf.data();
    for (int m = begin; m < end; m++) {
        const int i = atoms[m];
        const Vec3 xi = x[i];
        const double si = sg[i];
        Vec3 fi;
        for (int k = nbStart[m]; k < nbStart[m + 1]; k++) {
            const int j = nb[k];
            const Vec3 d = xi - x[j];
            const double r2 = d.dot(d), s = 0.5 * (si + sg[j]), s2 = s * s;
            if (r2 >= RANGE2 * s2)
                continue;
            const double q = s2 / r2, s6 = q * q * q;
            energy += eps * (4 * s6 * (s6 - 1) + 1);
            fi += d * (24 * eps * s6 * (2 * s6 - 1) / r2);
        }
        if (store)
            f[i] = fi;
        else
            f[i] += fi;
    }
    return 0.5 * energy;
}

double ReferenceCalcShellForceKernel::computeWca(ContextImpl& context, const Vec3* x, Vec3* f, bool store) {
    if (threads == 0)
        setUpThreads(context);
    const double eps = context.getParameter(names[0]);
    const int M = (int) atoms.size();
    if (store)
        std::fill(f, f + numParticles, Vec3());
    if (threads == 1) {
        if (!listBuilt || wcaListStale(x, 0, M))
            buildWcaList(x);
        return wcaRange(x, f, 0, M, eps, store);
    }
    // thread t: the terms (particles) [termBegin[t], termBegin[t + 1]), as for the other kinds
    bool stale = !listBuilt;
    if (!stale) {
        pool->run([&](int t) { threadStale[t] = wcaListStale(x, termBegin[t], termBegin[t + 1]); });
        for (int t = 0; t < threads; t++)
            stale = stale || threadStale[t];
    }
    if (stale)
        buildWcaList(x);
    pool->run([&](int t) { threadEnergy[t] = wcaRange(x, f, termBegin[t], termBegin[t + 1], eps, store); });
    double energy = 0;
    for (int t = 0; t < threads; t++)
        energy += threadEnergy[t];
    return energy;
}

} // namespace OmmCoreShell
