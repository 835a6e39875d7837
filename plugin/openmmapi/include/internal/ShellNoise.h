#ifndef OMM_CORESHELL_SHELLNOISE_H_
#define OMM_CORESHELL_SHELLNOISE_H_

// The noise of ShellIntegrator, defined once for every platform's kernel and for the tests:
// SplitMix64 streams keyed by (seed, step, particle), normals by a 128-layer ziggurat (Marsaglia &
// Tsang 2000, with the layer and the abscissa taken from different bits of each draw).  A kernel for
// another platform draws the same numbers by the same arithmetic (integers, exp and log).

#include "openmm/Vec3.h"
#include <cmath>
#include <cstdint>

namespace OmmCoreShell {
namespace noise {
// Internal linkage, as when this code was local to the step's file: each library gets its own copy,
// which the compiler may inline and specialise (a shared library's external inline functions stay
// interposable).
namespace {

using std::exp;
using std::fabs;
using std::log;
using std::sqrt;


const uint64_t GOLDEN = 0x9E3779B97F4A7C15ULL;

inline uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

struct Stream {
    uint64_t s;
    uint64_t next() { return mix64(s += GOLDEN); }
    // Uniform on (0, 1].
    double uniform() { return ((next() >> 11) + 1) * 0x1p-53; }
};

// Layer i (0 <= i < 128) has right edge X[i]; layers 1..127 span heights F[i]..F[i+1] with
// F[i] = exp(-X[i]^2/2), layer 0 is the base strip of height F[1] plus the tail beyond X[1] = R.
// Every layer has area V.
struct Ziggurat {
    static constexpr double R = 3.442619855899;
    static constexpr double V = 9.91256303526217e-3;
    double X[129], F[129];
    Ziggurat() {
        auto f = [](double x) { return exp(-0.5 * x * x); };
        X[0] = V / f(R);
        X[1] = R;
        for (int i = 1; i < 127; i++)
            X[i + 1] = sqrt(-2 * log(V / X[i] + f(X[i])));
        X[128] = 0;
        F[0] = f(R);
        for (int i = 1; i < 128; i++)
            F[i] = f(X[i]);
        F[128] = 1;
    }
    double normal(Stream& st) const {
        for (;;) {
            const uint64_t b = st.next();
            const int i = (int) (b & 127);
            const double u = (double) ((int64_t) b >> 11) * 0x1p-52;  // [-1, 1)
            const double z = u * X[i];
            if (fabs(z) < X[i + 1])
                return z;
            if (i == 0) {  // the tail beyond R
                double a, c;
                do {
                    a = -log(st.uniform()) / R;
                    c = -log(st.uniform());
                } while (c + c < a * a);
                return u < 0 ? -(R + a) : R + a;
            }
            if (F[i] + st.uniform() * (F[i + 1] - F[i]) < exp(-0.5 * z * z))
                return z;
        }
    }
};

inline const Ziggurat& ziggurat() {
    static const Ziggurat table;
    return table;
}

inline Stream streamOf(uint64_t key, long long step, int particle) {
    return Stream{mix64(mix64(key ^ (uint64_t) step) + (uint64_t) particle * GOLDEN)};
}

/** The generator key of a seed. */
inline uint64_t keyOf(int seed) { return mix64((uint64_t) (uint32_t) seed + 0x5DEECE66DULL); }

/** The three standard normals of a particle at a step: the one definition that every kernel and the
 *  tests share. */
inline OpenMM::Vec3 particleNormals(const Ziggurat& z, uint64_t key, long long step, int particle) {
    Stream st = streamOf(key, step, particle);
    const double r0 = z.normal(st), r1 = z.normal(st), r2 = z.normal(st);
    return OpenMM::Vec3(r0, r1, r2);
}

} // namespace
} // namespace noise
} // namespace OmmCoreShell

#endif
