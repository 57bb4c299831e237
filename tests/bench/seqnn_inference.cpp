// The rupture models' inference per 10 s window (vita_seqnn): LSTM, GRU and BiLSTM at the
// sizes a hyper-parameter search tries (hidden 32-128, 1-3 layers), on the audio window
// (10 x 25) and the face window (10 x 35). Thread CPU time of one prediction on one core, by
// the single-precision Predictor that the detector runs (the goal: under 1 ms) and by the
// double-precision Network that training uses. Then one training epoch (fit, batch 32, Adam,
// backpropagation through time) on random windows of the paper's audio tensor, 3602 x 10 x 25.
#include "bench.hpp"

#include <vita_seqnn/network.hpp>
#include <vita_seqnn/train.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

namespace vita_bench {

namespace {

// Thread CPU time of each of `runs` calls, after one that warms the allocator and the caches.
template <typename Call>
Stats cpu_us_per_call(Call&& call, int runs) {
  volatile double sink = call();
  std::vector<double> us;
  for (int i = 0; i < runs; ++i) {
    const double c0 = thread_cpu_us();
    sink = call();
    us.push_back(thread_cpu_us() - c0);
  }
  (void)sink;
  return summarize(us);
}

}  // namespace

nlohmann::json run_seqnn_inference(const Settings& settings) {
  std::printf("\n== Rupture model inference per 10 s window (vita_seqnn, one thread, thread CPU time) ==\n");
  std::printf("  %-7s %6s %6s %6s %10s %12s %12s %12s\n", "model", "inputs", "hidden", "layers", "params",
              "float p50 ms", "float p99 ms", "double p50 ms");
  const std::vector<std::string> models = {"lstm", "gru", "bilstm"};
  const std::vector<int> hiddens = settings.quick ? std::vector<int>{32} : std::vector<int>{32, 64, 128};
  const std::vector<int> layer_counts = settings.quick ? std::vector<int>{1} : std::vector<int>{1, 2, 3};
  const int runs = settings.quick ? 20 : 400;
  nlohmann::json rows = nlohmann::json::array();
  double worst_p50 = 0;
  vita::seqnn::Rng rng(17);
  for (const int inputs : {25, 35}) {
    vita::seqnn::Sequence window(10, inputs);
    for (Eigen::Index k = 0; k < window.size(); ++k) window.data()[k] = rng.uniform(-2, 2);
    for (const auto& model : models)
      for (const int hidden : hiddens)
        for (const int layers : layer_counts) {
          vita::seqnn::Architecture a;
          vita::seqnn::set_model_name(a, model);
          a.inputs = inputs;
          a.hidden = hidden;
          a.layers = layers;
          const vita::seqnn::Network net(a, 1);
          const vita::seqnn::Predictor frozen(net);
          const Stats single = cpu_us_per_call([&] { return frozen.predict(window); }, runs);
          const Stats twice = cpu_us_per_call([&] { return net.predict(window); }, runs);
          worst_p50 = std::max(worst_p50, single.p50);
          std::printf("  %-7s %6d %6d %6d %10ld %12.3f %12.3f %12.3f\n", model.c_str(), inputs, hidden, layers,
                      static_cast<long>(net.parameter_count()), single.p50 / 1e3, single.p99 / 1e3, twice.p50 / 1e3);
          rows.push_back({{"model", model},
                          {"inputs", inputs},
                          {"hidden", hidden},
                          {"layers", layers},
                          {"parameters", net.parameter_count()},
                          {"predictor_float_cpu_us", to_json(single)},
                          {"network_double_cpu_us", to_json(twice)}});
        }
  }
  std::printf("  worst float p50 %.3f ms (goal: under 1 ms)\n", worst_p50 / 1e3);

  const int windows = settings.quick ? 64 : 3602;
  std::printf("\n  one training epoch, %d windows of 10 x 25, batch 32 (thread CPU time)\n", windows);
  std::printf("  %-7s %6s %6s %12s\n", "model", "hidden", "layers", "s / epoch");
  std::vector<vita::seqnn::Sequence> train_x;
  std::vector<int> train_y;
  for (int i = 0; i < windows; ++i) {
    vita::seqnn::Sequence w(10, 25);
    for (Eigen::Index k = 0; k < w.size(); ++k) w.data()[k] = rng.uniform(-2, 2);
    train_x.push_back(w);
    train_y.push_back(static_cast<int>(rng.below(2)));
  }
  nlohmann::json epochs = nlohmann::json::array();
  for (const auto& model : models)
    for (const int hidden : hiddens)
      for (const int layers : settings.quick ? std::vector<int>{1} : std::vector<int>{1, 2}) {
        vita::seqnn::Architecture a;
        vita::seqnn::set_model_name(a, model);
        a.inputs = 25;
        a.hidden = hidden;
        a.layers = layers;
        a.dropout = 0.2;
        vita::seqnn::Network net(a, 1);
        vita::seqnn::FitOptions options;
        options.max_epochs = 1;
        options.validation_fraction = 0;
        const double c0 = thread_cpu_us();
        vita::seqnn::fit(net, train_x, train_y, options);
        const double seconds = (thread_cpu_us() - c0) / 1e6;
        std::printf("  %-7s %6d %6d %12.2f\n", model.c_str(), hidden, layers, seconds);
        epochs.push_back({{"model", model}, {"hidden", hidden}, {"layers", layers}, {"cpu_s_per_epoch", seconds}});
      }
  return {{"window_steps", 10},          {"cases", rows},           {"worst_p50_ms", worst_p50 / 1e3}, {"goal_ms", 1.0},
          {"training_windows", windows}, {"training_epoch", epochs}};
}

}  // namespace vita_bench
