#ifndef OMM_CORESHELL_SPINPOOL_H_
#define OMM_CORESHELL_SPINPOOL_H_

// The threads of the compiled shell force and integrator on the CPU platform: one pool per Context,
// shared by its ShellForces and its ShellIntegrator.
//
// OpenMM's ThreadPool hands every task over through a condition variable: the caller sleeps and
// each worker is woken by the kernel, 10 to 30 us per hand-over on a virtual machine, several times
// per step.  Here the caller runs part 0 itself and the workers wait by spinning: with a pause
// instruction for a few microseconds, then yielding the core (so that OpenMM's own threads, which
// run the excluded volume and the step's bookkeeping between our tasks, get it), and after
// SPIN_US without work they sleep on a condition variable until the next task.

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace OmmCoreShell {

class SpinPool {
public:
    /** A pool of n threads in all: the caller of run() and n - 1 workers. */
    explicit SpinPool(int n);
    ~SpinPool();
    int getNumThreads() const { return numThreads; }
    /** Run task(t) for t = 0 .. n-1 (t = 0 on the calling thread); returns when all are done. */
    void run(const std::function<void(int)>& task);
    /** The pool of the Context identified by key (created with n threads, or replaced if its size
     *  differs); it lives while a holder of the returned pointer does. */
    static std::shared_ptr<SpinPool> of(const void* key, int n);

private:
    void work(int index);
    static void relax(int& rounds);
    int numThreads;
    const std::function<void(int)>* task = nullptr;
    std::atomic<unsigned long long> generation{0};
    std::atomic<int> remaining{0};
    std::atomic<int> sleepers{0};
    std::atomic<bool> stopping{false};
    std::mutex lock;
    std::condition_variable wake;
    std::vector<std::thread> workers;
};

} // namespace OmmCoreShell

#endif
