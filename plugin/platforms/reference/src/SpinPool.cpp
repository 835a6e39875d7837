#include "SpinPool.h"
#include <chrono>
#include <map>
#include <sched.h>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SPINPOOL_PAUSE() _mm_pause()
#else
#define SPINPOOL_PAUSE() ((void) 0)
#endif

using namespace std;

namespace OmmCoreShell {

// Pause-spin rounds before yielding, and microseconds of waiting before a worker sleeps.
static const int PAUSE_ROUNDS = 2000;
static const int SPIN_US = 200;

SpinPool::SpinPool(int n) : numThreads(n < 1 ? 1 : n) {
    for (int t = 1; t < numThreads; t++)
        workers.emplace_back(&SpinPool::work, this, t);
}

SpinPool::~SpinPool() {
    {
        unique_lock<mutex> guard(lock);
        stopping.store(true);
        generation.fetch_add(1);
    }
    wake.notify_all();
    for (auto& w : workers)
        w.join();
}

void SpinPool::relax(int& rounds) {
    if (++rounds < PAUSE_ROUNDS)
        SPINPOOL_PAUSE();
    else
        sched_yield();
}

void SpinPool::run(const function<void(int)>& f) {
    if (numThreads == 1) {
        f(0);
        return;
    }
    task = &f;
    remaining.store(numThreads - 1);
    generation.fetch_add(1);  // seq_cst: a worker about to sleep sees it, or is seen in sleepers
    if (sleepers.load() > 0) {
        unique_lock<mutex> guard(lock);
        wake.notify_all();
    }
    f(0);
    int rounds = 0;
    while (remaining.load(memory_order_acquire) > 0)
        relax(rounds);
}

void SpinPool::work(int index) {
    unsigned long long seen = 0;
    for (;;) {
        int rounds = 0;
        auto start = chrono::steady_clock::now();
        while (generation.load(memory_order_acquire) == seen) {
            relax(rounds);
            if (rounds >= PAUSE_ROUNDS && (rounds & 63) == 0 &&
                chrono::steady_clock::now() - start > chrono::microseconds(SPIN_US)) {
                unique_lock<mutex> guard(lock);
                sleepers.fetch_add(1);
                wake.wait(guard, [&] { return generation.load() != seen; });
                sleepers.fetch_sub(1);
                break;
            }
        }
        seen = generation.load(memory_order_acquire);
        if (stopping.load())
            return;
        (*task)(index);
        remaining.fetch_sub(1, memory_order_release);
    }
}

shared_ptr<SpinPool> SpinPool::of(const void* key, int n) {
    static mutex registryLock;
    static map<const void*, weak_ptr<SpinPool>> registry;
    lock_guard<mutex> guard(registryLock);
    for (auto it = registry.begin(); it != registry.end();)  // forget the pools of deleted Contexts
        it = it->second.expired() ? registry.erase(it) : next(it);
    auto& slot = registry[key];
    shared_ptr<SpinPool> pool = slot.lock();
    if (!pool || pool->getNumThreads() != n) {
        pool = make_shared<SpinPool>(n);
        slot = pool;
    }
    return pool;
}

} // namespace OmmCoreShell
