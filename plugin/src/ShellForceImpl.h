#ifndef OMM_CORESHELL_SHELLFORCEIMPL_H_
#define OMM_CORESHELL_SHELLFORCEIMPL_H_

#include "ShellForce.h"
#include "openmm/Vec3.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/internal/CustomCPPForceImpl.h"
#include "SpinPool.h"
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace OmmCoreShell {

class ShellForceImpl : public OpenMM::CustomCPPForceImpl {
public:
    explicit ShellForceImpl(const ShellForce& owner);
    void initialize(OpenMM::ContextImpl& context) override;
    const ShellForce& getOwner() const override { return owner; }
    std::map<std::string, double> getDefaultParameters() override;
    std::vector<std::pair<int, int>> getBondedParticles() const override;
    void updateParametersInContext(OpenMM::ContextImpl& context);
    // On the Reference and CPU platforms the forces are added straight into the platform's force
    // array on the Context's thread pool; elsewhere CustomCPPForceImpl's kernel calls computeForce.
    double calcForcesAndEnergy(OpenMM::ContextImpl& context, bool includeForces, bool includeEnergy,
                               int groups) override;
    double computeForce(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions,
                        std::vector<OpenMM::Vec3>& forces) override;

private:
    void copyRestValues();
    void setUpThreads(OpenMM::ContextImpl& context);
    // The energy of every term, their forces stored into f (store) or added to it.
    double compute(OpenMM::ContextImpl& context, const OpenMM::Vec3* x, OpenMM::Vec3* f, bool store);
    // Adds the forces of terms [begin, end) into f; returns their energy.
    double evaluate(const OpenMM::Vec3* x, OpenMM::Vec3* f, int begin, int end, const double* p) const;

    // wca: a Verlet list over the force's particles (ShellForceWca.cpp).
    void setUpWca();
    double computeWca(OpenMM::ContextImpl& context, const OpenMM::Vec3* x, OpenMM::Vec3* f, bool store);
    bool wcaListStale(const OpenMM::Vec3* x, int begin, int end) const;
    void buildWcaList(const OpenMM::Vec3* x);
    double wcaRange(const OpenMM::Vec3* x, OpenMM::Vec3* f, int begin, int end, double eps, bool store) const;

    const ShellForce& owner;
    int kind, plasticity, per, numParticles = 0;
    std::vector<int> atoms;          // per particles per term, contiguous
    std::vector<double> rest;        // r0 or theta0
    std::vector<double> cos0, sin0;  // of each theta0 (bend)
    std::vector<std::string> names;  // global parameters read at each evaluation
    // Threads: term chunk [termBegin[t], termBegin[t+1]) adds into buffer t over particles [lo[t], hi[t]];
    // particle chunk [partBegin[t], partBegin[t+1]) is reduced by thread t.
    int threads = 0;
    bool direct = false;                      // Reference or CPU platform: add into its force array
    std::vector<OpenMM::Vec3> scratch;        // forces of an energy-only evaluation
    std::shared_ptr<SpinPool> pool;           // the Context's, with threads > 1
    std::vector<int> termBegin, partBegin, lo, hi;
    std::vector<std::vector<OpenMM::Vec3>> buffers;
    std::vector<double> threadEnergy;
    std::vector<char> threadStale;
    // wca
    std::vector<int> exclStart, excl;  // per particle (CSR), sorted
    std::vector<double> sigmaOf;       // per particle
    std::vector<int> nbStart, nb;      // the Verlet list of each term's particle (both directions)
    std::vector<OpenMM::Vec3> xBuilt;  // each term's particle at the last build
    bool listBuilt = false;
    double skin = 0;
};

} // namespace OmmCoreShell

#endif
