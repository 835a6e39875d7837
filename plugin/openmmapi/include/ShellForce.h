#ifndef OMM_CORESHELL_SHELLFORCE_H_
#define OMM_CORESHELL_SHELLFORCE_H_

// One energy term of the core-shell model (omm_coreshell.model.forces) as a compiled OpenMM Force.
//
// A ShellForce holds terms of one kind; the package adds one ShellForce per kind so that each keeps
// its own force group and name.  Energies (reduced units), the same as the package's Custom forces:
//
//   stretch      2 particles/term, rest r0:      E = ks (r - r0)^2 / 2
//   bend         3 particles/term, rest theta0:  d = theta - theta0, theta = atan2(|u x w|, u.w)
//       plasticity "none":           E = kb d^2 / 2
//                  "softening":      E = kb (d^2/2 - max(0, |d| - dy)^2 / 4)
//                  "permanent_set":  E = kb (d^2/2 - max(0, |d| - dy)^2 / 2)
//                  "torque_halved":  E = kb d^2 / 2 for |d| < dy, kb (d^2 + dy^2) / 4 beyond
//   core         1 particle/term:  WCA on d = sqrt(x^2 + y^2) - core_radius
//   wall_fixed   1 particle/term:  WCA on d = z - wall_fixed_z
//   wall_moving  1 particle/term:  WCA on d = wall_moving_z - z
//   wca          1 particle/term, rest sigma_i:  WCA between every two of the force's particles that
//                are not an exclusion (the stretching bonds), on their distance r, with sigma the
//                mean of the two sigma_i; found through a Verlet list (cells of the cutoff plus
//                getSkin(), rebuilt when a particle has moved half the skin since the last build)
//   WCA: E = eps (4 s6 (s6 - 1) + 1), s6 = (sigma/d)^6, for d <= 2^(1/6) sigma, else 0.
//
// Global parameters (read from the Context at every evaluation, so Context::setParameter works):
//   stretch: shell_ks;  bend: shell_kb (+ shell_yield unless plasticity is "none");
//   core: core_radius, core_eps, core_sigma;
//   wall_fixed: wall_fixed_z, wall_eps, wall_sigma;  wall_moving: wall_moving_z, wall_eps, wall_sigma;
//   wca: wca_eps.
//
// The forces are computed by the platform's CalcShellForceKernel (ShellKernels.h; platforms/reference
// for the Reference and CPU platforms: a Context on another platform is refused by OpenMM).  On the
// CPU platform the work is split over as many threads as the platform's "Threads" property; on the
// Reference platform over setNumThreads() threads (0, the default, means 1).  For a given thread
// count the result is bitwise reproducible (fixed partition, fixed order of the sums).  XML: the
// serialization proxy "OmmCoreShellForce" (serialization/).

#include "openmm/Context.h"
#include "openmm/Force.h"
#include <string>
#include <vector>

namespace OmmCoreShell {

class ShellForce : public OpenMM::Force {
public:
    enum Kind { Stretch = 0, Bend = 1, Core = 2, WallFixed = 3, WallMoving = 4, Wca = 5 };
    enum Plasticity { None = 0, Softening = 1, PermanentSet = 2, TorqueHalved = 3 };

    /** A force of the given kind ("stretch", "bend", "core", "wall_fixed", "wall_moving" or "wca"), no terms.
     *  plasticity applies to "bend" only ("none", "softening", "permanent_set", "torque_halved").
     *  The global parameters of the kind are created with default 0; set them with setParameterDefault. */
    explicit ShellForce(const std::string& kind, const std::string& plasticity = "none");

    const std::string& getKind() const;
    int getKindIndex() const { return kind; }
    const std::string& getPlasticity() const;
    int getPlasticityIndex() const { return plasticity; }
    /** Particles per term: 2 (stretch), 3 (bend) or 1. */
    int getParticlesPerTerm() const;

    int getNumTerms() const { return (int) rest.size(); }
    /** Add a term: its particles (getParticlesPerTerm() of them) and rest value (r0 or theta0; ignored
     *  by the external kinds).  Returns its index. */
    int addTerm(const std::vector<int>& particles, double restValue = 0.0);
    /** Add many terms at once: particles flat (getParticlesPerTerm() per term), one rest value per term. */
    void addTerms(const std::vector<int>& particles, const std::vector<double>& restValues);
    std::vector<int> getTermParticles(int index) const;
    double getRestValue(int index) const;
    void setRestValue(int index, double value);
    const std::vector<int>& getParticles() const { return particles; }
    const std::vector<double>& getRestValues() const { return rest; }
    /** Replace every rest value (as many as terms). */
    void setRestValues(const std::vector<double>& values);

    /** wca: pairs that do not interact (flat, two particles per pair). */
    void addExclusions(const std::vector<int>& pairs);
    const std::vector<int>& getExclusions() const { return exclusions; }
    int getNumExclusions() const { return (int) exclusions.size() / 2; }
    /** wca: the Verlet list's skin (length units, default 0.3). */
    double getSkin() const { return skin; }
    void setSkin(double value);

    int getNumGlobalParameters() const { return (int) paramNames.size(); }
    const std::string& getGlobalParameterName(int index) const;
    double getGlobalParameterDefaultValue(int index) const;
    void setGlobalParameterDefaultValue(int index, double value);
    /** Set the default of a global parameter by name (an error if this kind has no such parameter). */
    void setParameterDefault(const std::string& name, double value);

    /** Threads used on the Reference platform (0: 1); the CPU platform always uses its "Threads"
     *  property. */
    int getNumThreads() const { return numThreads; }
    void setNumThreads(int n);
    /** Below this many terms the force is evaluated on the calling thread, whatever the thread count
     *  (the hand-over to the pool costs more than such a force).  Default by kind: 4096 (bend),
     *  16384 (stretch), 65536 (core, walls: a few ns per particle), 2048 (wca). */
    int getParallelThreshold() const { return parallelThreshold; }
    void setParallelThreshold(int n);

    /** Copy the rest values into a Context (parameter values are set with Context::setParameter).
     *  The particles and the number of terms cannot change. */
    void updateParametersInContext(OpenMM::Context& context);

    bool usesPeriodicBoundaryConditions() const { return false; }

    static const std::vector<std::string>& kindNames();
    static const std::vector<std::string>& plasticityNames();

protected:
    OpenMM::ForceImpl* createImpl() const;

private:
    int kind, plasticity, numThreads, parallelThreshold;
    double skin = 0.3;
    std::vector<int> particles, exclusions;
    std::vector<double> rest;
    std::vector<std::string> paramNames;
    std::vector<double> paramDefaults;
};

} // namespace OmmCoreShell

#endif
