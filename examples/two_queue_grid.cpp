// The paper's two-queue example under the sample-efficient grid planner, as a library call:
// build a RunSpec, run it, print the summary and the stability verdict.
//
//   two_queue_grid [STEPS]

#include <cstdlib>
#include <iostream>

#include <stablerl/stablerl.hpp>

int main(int argc, char** argv) {
  stablerl::RunSpec spec;
  // Two queues, one server, Bernoulli arrivals (0.3, 0.3), services (0.9, 0.9): Section 1.
  spec.model = "two_queue(lambda=[0.3,0.3],mu=[0.9,0.9])";
  // The epsilon-grid oracle of Section 3.2 with eps = 1 (exact on queue lengths), Boltzmann
  // choice at tau = 0.01.
  spec.policy = "grid-sparse-sampling(C=10,H=8,tau=0.01)";
  spec.simulation.steps = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 2000;
  spec.simulation.reps = 4;
  spec.simulation.seed = 1;
  try {
    stablerl::RunResult result = stablerl::run(spec);
    std::cout << stablerl::human_summary(result);
    // Every figure is a typed field: no JSON needed to read the verdict or a tail probability.
    const stablerl::StabilityReport& st = *result.stability;
    std::cout << "typed    verdict " << st.verdict << ", slope " << st.growth.slope << " per step"
              << ", P(||s|| > " << st.tail[1].b << ") = " << st.tail[1].p << "\n";
    return st.verdict == "unstable" ? 1 : 0;
  } catch (const stablerl::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
}
