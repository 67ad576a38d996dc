#include "srpose/model/srpose_model.h"

#include <dlfcn.h>
#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>
#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "srpose/geometry/rotation.h"

namespace srpose {
namespace {

namespace nn = torch::nn;

// Logit for masked keys: finite, so a row with no valid key stays finite (uniform).
constexpr double kMaskedLogit = -1e30;

nn::Sequential MakeFfn(int d) {
  // Names .0 .1 .3 match the released keys (GELU at .2 has no parameters).
  return nn::Sequential(nn::Linear(2 * d, 2 * d),
                        nn::LayerNorm(nn::LayerNormOptions({2 * d}).eps(1e-5)), nn::GELU(),
                        nn::Linear(2 * d, d));
}

nn::Sequential MakeHead(int d, int out) {
  return nn::Sequential(nn::Linear(2 * d, d), nn::ReLU(), nn::Linear(d, d / 2), nn::ReLU(),
                        nn::Linear(d / 2, out));
}

// [B, M, H*dh] -> [B, H, M, dh]
torch::Tensor SplitHeads(const torch::Tensor& x, int heads) {
  return x.view({x.size(0), x.size(1), heads, -1}).transpose(1, 2);
}

// [B, H, M, dh] -> [B, M, H*dh]
torch::Tensor MergeHeads(const torch::Tensor& x) {
  return x.transpose(1, 2).reshape({x.size(0), x.size(2), -1});
}

torch::Tensor MaskedMean(const torch::Tensor& x, const torch::Tensor& mask) {
  if (!mask.defined()) return x.mean(1);
  const auto m = mask.unsqueeze(-1).to(x.dtype());
  return (x * m).sum(1) / m.sum(1).clamp_min(1.0);
}

void CheckTensor(const torch::Tensor& t, const char* name, int64_t rank) {
  SRPOSE_CHECK(t.defined(), "model input '", name, "' is missing");
  SRPOSE_CHECK(t.dim() == rank, "model input '", name, "' must have ", rank, " dimensions, got ",
               t.sizes());
  SRPOSE_CHECK(t.is_floating_point() || t.scalar_type() == torch::kBool, "model input '", name,
               "' must be floating point, got ", t.scalar_type());
  if (t.is_floating_point()) {
    SRPOSE_CHECK(torch::isfinite(t).all().item<bool>(), "model input '", name,
                 "' contains NaN or infinite values");
  }
}

}  // namespace

void CheckPoseInput(const PoseInput& in, int descriptor_dim, bool object_task,
                    bool need_image_size) {
  CheckTensor(in.keypoints0, "keypoints0", 3);
  CheckTensor(in.keypoints1, "keypoints1", 3);
  CheckTensor(in.descriptors0, "descriptors0", 3);
  CheckTensor(in.descriptors1, "descriptors1", 3);
  CheckTensor(in.intrinsics0, "intrinsics0", 3);
  CheckTensor(in.intrinsics1, "intrinsics1", 3);
  const int64_t B = in.keypoints0.size(0);
  const int64_t M = in.keypoints0.size(1), N = in.keypoints1.size(1);
  SRPOSE_CHECK(M > 0 && N > 0, "model input has no keypoints (view 0: ", M, ", view 1: ", N, ")");
  SRPOSE_CHECK(in.keypoints0.size(2) == 2 && in.keypoints1.size(2) == 2,
               "keypoints must be [B, M, 2] (x, y), got ", in.keypoints0.sizes(), " and ",
               in.keypoints1.sizes());
  SRPOSE_CHECK(in.descriptors0.sizes() == torch::IntArrayRef({B, M, descriptor_dim}),
               "descriptors0 must be [", B, ", ", M, ", ", descriptor_dim, "] for this model, got ",
               in.descriptors0.sizes());
  SRPOSE_CHECK(in.descriptors1.sizes() == torch::IntArrayRef({B, N, descriptor_dim}),
               "descriptors1 must be [", B, ", ", N, ", ", descriptor_dim, "] for this model, got ",
               in.descriptors1.sizes());
  SRPOSE_CHECK(in.keypoints1.size(0) == B, "keypoints1 batch ", in.keypoints1.size(0),
               " != keypoints0 batch ", B);
  for (const auto* K : {&in.intrinsics0, &in.intrinsics1}) {
    SRPOSE_CHECK(K->sizes() == torch::IntArrayRef({B, 3, 3}), "intrinsics must be [", B,
                 ", 3, 3], got ", K->sizes());
    const auto det = torch::det(K->to(torch::kFloat64));
    SRPOSE_CHECK((det.abs() > 1e-12).all().item<bool>(),
                 "intrinsics matrix is singular (det = ", det.abs().min().item<double>(), ")");
  }
  if (in.mask0.defined()) {
    SRPOSE_CHECK(in.mask0.sizes() == torch::IntArrayRef({B, M}), "mask0 must be [B, M]");
  }
  if (in.mask1.defined()) {
    SRPOSE_CHECK(in.mask1.sizes() == torch::IntArrayRef({B, N}), "mask1 must be [B, N]");
  }
  if (need_image_size) {
    for (const auto* s : {&in.image_size0, &in.image_size1}) {
      SRPOSE_CHECK(s->defined() && s->sizes() == torch::IntArrayRef({B, 2}),
                   "image_size0/1 [B, 2] are required when model.intrinsic_calibration is off");
      SRPOSE_CHECK((*s > 0).all().item<bool>(), "image sizes must be positive");
    }
  }
  if (object_task) {
    SRPOSE_CHECK(in.bbox0.defined() && in.bbox0.sizes() == torch::IntArrayRef({B, 4}),
                 "the object task needs bbox0 [B, 4] = (x0, y0, x1, y1)");
    SRPOSE_CHECK(torch::isfinite(in.bbox0).all().item<bool>(), "bbox0 contains NaN or inf");
    const auto b = in.bbox0;
    SRPOSE_CHECK((b.select(1, 2) >= b.select(1, 0)).all().item<bool>() &&
                     (b.select(1, 3) >= b.select(1, 1)).all().item<bool>(),
                 "bbox0 is inverted (need x0 <= x1 and y0 <= y1), got ", b);
  }
}

SelfBlockImpl::SelfBlockImpl(int d_model, int num_heads)
    : num_heads_(num_heads), head_dim_(d_model / num_heads) {
  Wqkv = register_module("Wqkv", nn::Linear(d_model, 3 * d_model));
  out_proj = register_module("out_proj", nn::Linear(d_model, d_model));
  ffn = register_module("ffn", MakeFfn(d_model));
}

torch::Tensor SelfBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& encoding,
                                     const torch::Tensor& key_mask) {
  const int64_t B = x.size(0), M = x.size(1);
  // Wqkv's output is interleaved per head: feature h * 3dh + j * 3 + c, c = q, k, v.
  const auto qkv = Wqkv(x).view({B, M, num_heads_, head_dim_, 3});
  auto q = qkv.select(-1, 0);
  auto k = qkv.select(-1, 1);
  const auto v = qkv.select(-1, 2).transpose(1, 2);
  if (encoding.defined()) {
    const auto e = encoding.unsqueeze(2);  // shared by every head
    q = q + e;
    k = k + e;
  }
  q = q.transpose(1, 2);
  k = k.transpose(1, 2);
  auto scores = torch::matmul(q, k.transpose(-2, -1)).mul_(1.0 / std::sqrt(double(head_dim_)));
  if (key_mask.defined()) scores.masked_fill_(~key_mask.view({B, 1, 1, M}), kMaskedLogit);
  const auto context = torch::matmul(torch::softmax(scores, -1), v);
  const auto message = out_proj(MergeHeads(context));
  return x + ffn->forward(torch::cat({x, message}, -1));
}

CrossBlockImpl::CrossBlockImpl(int d_model, int num_heads, double init_logit)
    : num_heads_(num_heads), head_dim_(d_model / num_heads) {
  to_qk = register_module("to_qk", nn::Linear(d_model, d_model));
  if (init_logit > 0) {
    // A constant bias b adds |b|^2 / sqrt(dh) to every score; multiplied by S it favours
    // the descriptor matches (S near 1) over the rest (S near 1/2) from the first step.
    torch::NoGradGuard no_grad;
    to_qk->bias.fill_(std::sqrt(init_logit / std::sqrt(double(head_dim_))));
  }
  to_v = register_module("to_v", nn::Linear(d_model, d_model));
  to_out = register_module("to_out", nn::Linear(d_model, d_model));
  ffn = register_module("ffn", MakeFfn(d_model));
}

std::pair<torch::Tensor, torch::Tensor> CrossBlockImpl::forward(
    const torch::Tensor& x0, const torch::Tensor& x1, const torch::Tensor& prior,
    const torch::Tensor& mask0, const torch::Tensor& mask1, torch::Tensor* attention01) {
  const double scale = std::pow(double(head_dim_), -0.25);
  const auto a0 = SplitHeads(to_qk(x0), num_heads_) * scale;
  const auto a1 = SplitHeads(to_qk(x1), num_heads_) * scale;
  const auto b0 = SplitHeads(to_v(x0), num_heads_);
  const auto b1 = SplitHeads(to_v(x1), num_heads_);
  auto sim = torch::matmul(a0, a1.transpose(-2, -1));  // [B, H, M, N]
  if (prior.defined()) sim.mul_(prior.unsqueeze(1));   // guidance multiplies, never adds
  const int64_t B = x0.size(0), M = x0.size(1), N = x1.size(1);
  const auto sim01 =
      mask1.defined() ? sim.masked_fill(~mask1.view({B, 1, 1, N}), kMaskedLogit) : sim;
  const auto sim10 =
      mask0.defined() ? sim.masked_fill(~mask0.view({B, 1, M, 1}), kMaskedLogit) : sim;
  const auto attn01 = torch::softmax(sim01, -1);
  const auto attn10 = torch::softmax(sim10, -2);
  if (attention01) *attention01 = attn01.mean(1);
  const auto m0 = to_out(MergeHeads(torch::matmul(attn01, b1)));
  const auto m1 = to_out(MergeHeads(torch::matmul(attn10.transpose(-2, -1), b0)));
  return {x0 + ffn->forward(torch::cat({x0, m0}, -1)), x1 + ffn->forward(torch::cat({x1, m1}, -1))};
}

// ---------------------------------------------------------------------------------------
// Fused CPU inference (docs/PERFORMANCE.md). Same math as the blocks' forward above:
// - both views' tokens live in one [B, M + N, *] buffer, so every shared-weight Linear is
//   one product over all tokens;
// - Wqkv's rows are permuted (per call, a 3d x d copy) so q, k and v come out as three
//   contiguous blocks; q += e, k += e are applied in place and the 1/sqrt(dh) scale is the
//   product's alpha;
// - work is split into row blocks (projections, and out_proj + LayerNorm + GELU + ffn of a
//   block in one go, its [rows, 2d] intermediates staying in cache) and attention query
//   tiles (scores, prior, mask and softmax of a [rows, keys] tile in a per-worker buffer,
//   then one product writes the tile's context). The cross block's column softmax (attn10)
//   is the row softmax of the transposed problem: its tiles recompute a1 a0^T against the
//   transposed prior (one extra M N d product) instead of a strided softmax over M;
// - the blocks run on a small pool of workers that wait passively (condition variable),
//   each with OpenBLAS and LibTorch single-threaded, so no two thread pools fight over the
//   cores and no spinning thread steals them (at::parallel_for would not help here: its
//   OpenMP pragma is compiled into the caller, and srpose is built without -fopenmp).
namespace {

constexpr int64_t kTileRows = 128;   // attention query rows per tile
constexpr int64_t kBlockRows = 256;  // token rows per projection / ffn block

using SetIntFn = void (*)(int);

// Workers that run Run(tasks, fn)'s tasks, claiming them one by one; the caller waits.
class TaskPool {
 public:
  static TaskPool& Get(int workers) {
    static std::mutex mutex;
    static std::unique_ptr<TaskPool> pool;
    std::lock_guard<std::mutex> lock(mutex);
    // A forked child has the pool object but not its threads: abandon it there.
    if (pool && pool->owner_ != ::getpid()) (void)pool.release();
    if (!pool || pool->size() != workers) {
      pool.reset();
      pool = std::make_unique<TaskPool>(workers);
    }
    return *pool;
  }

  explicit TaskPool(int workers) {
    for (int w = 0; w < workers; ++w) threads_.emplace_back([this, w] { Work(w); });
  }
  ~TaskPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& t : threads_) t.join();
  }
  int size() const { return static_cast<int>(threads_.size()); }

  // fn(task, worker) for task in [0, tasks); rethrows the first exception of a task.
  void Run(int64_t tasks, const std::function<void(int64_t, int)>& fn) {
    if (tasks <= 0) return;
    std::unique_lock<std::mutex> run_lock(run_mutex_);  // one Run at a time
    std::unique_lock<std::mutex> lock(mutex_);
    fn_ = &fn;
    tasks_ = tasks;
    next_ = 0;
    busy_ = size();
    error_ = nullptr;
    ++generation_;
    wake_.notify_all();
    done_.wait(lock, [this] { return busy_ == 0; });
    fn_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void Work(int worker) {
    // Ops inside a task stay on this thread: LibTorch (OpenMP) and OpenBLAS single-threaded.
    if (auto set = reinterpret_cast<SetIntFn>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"))) set(1);
    torch::NoGradGuard no_grad;
    uint64_t seen = 0;
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      const auto* fn = fn_;
      lock.unlock();
      std::exception_ptr error;
      for (int64_t task = next_++; task < tasks_; task = next_++) {
        try {
          (*fn)(task, worker);
        } catch (...) {
          if (!error) error = std::current_exception();
        }
      }
      lock.lock();
      if (error && !error_) error_ = error;
      if (--busy_ == 0) done_.notify_all();
    }
  }

  const pid_t owner_ = ::getpid();
  std::vector<std::thread> threads_;
  std::mutex run_mutex_, mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int64_t, int)>* fn_ = nullptr;
  int64_t tasks_ = 0;
  std::atomic<int64_t> next_{0};
  int busy_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

// OpenBLAS single-threaded for the scope of a fused forward (restored afterwards).
class ScopedSingleThreadBlas {
 public:
  ScopedSingleThreadBlas() : previous_(SetBlasThreads(1)) {}
  ~ScopedSingleThreadBlas() {
    if (previous_ > 1) SetBlasThreads(previous_);
  }
  ScopedSingleThreadBlas(const ScopedSingleThreadBlas&) = delete;
  ScopedSingleThreadBlas& operator=(const ScopedSingleThreadBlas&) = delete;

 private:
  int previous_;
};

// One attention problem of one batch element: queries q [Lq, H dh], keys k and values v
// [Lk, H dh] (row-strided views are fine), optional prior [Lq, Lk] (multiplies the scores),
// optional key bias [Lk] (0 or kMaskedLogit), context out [Lq, H dh].
struct AttentionJob {
  torch::Tensor q, k, v, prior, bias, out;
  torch::Tensor attention;  // optional [Lq, Lk]: accumulates the head-averaged softmax
  double scale = 1.0;       // applied to q k^T inside the product
};

struct AttentionTile {
  int job;
  int64_t row0, rows;
};

}  // namespace

// State of one fused forward: the tokens of both views, view 0 first, in X [B, L, d].
struct FusedInference {
  int64_t B, M, N, L, d;
  TaskPool* pool = nullptr;
  torch::Tensor X;                   // [B, L, d]
  torch::Tensor encoding;            // [B, L, dh] or undefined
  torch::Tensor key_bias;            // [B, L]: 0 or kMaskedLogit, or undefined (no masks)
  torch::Tensor prior;               // [B, M, N] or undefined
  torch::Tensor prior_t;             // [B, N, M]
  torch::Tensor qkv;                 // [B, L, 3d] projections (self: q | k | v, cross: a | b)
  torch::Tensor ctx;                 // [B, L, d] attention context
  torch::Tensor ffn_in, ffn_hidden;  // [workers, kBlockRows, 2d] ffn rows (contiguous)
  torch::Tensor ffn_mean, ffn_rstd;  // [workers, kBlockRows, 1] LayerNorm statistics
  torch::Tensor scores;              // [workers, kTileRows * max(M, N)] score tiles

  int64_t Start(int view) const { return view == 0 ? 0 : M; }
  int64_t Length(int view) const { return view == 0 ? M : N; }
  torch::Tensor Rows(const torch::Tensor& t, int64_t b, int view) const {
    return t[b].narrow(0, Start(view), Length(view));
  }
  torch::Tensor Bias(int64_t b, int view) const {
    return key_bias.defined() ? Rows(key_bias, b, view) : torch::Tensor();
  }
  int64_t Blocks() const { return (B * L + kBlockRows - 1) / kBlockRows; }
  int64_t BlockRows(int64_t block) const {
    return std::min(kBlockRows, B * L - block * kBlockRows);
  }

  // out = X W^T + bias, by row blocks; then per_block(rows [begin, begin + n)) if given.
  void Project(const torch::Tensor& weight, const torch::Tensor& bias, int64_t width,
               const std::function<void(int64_t, int64_t)>& per_block) {
    const auto x = X.view({B * L, d}), wt = weight.t();
    auto out = qkv.view({B * L, -1}).narrow(1, 0, width);
    pool->Run(Blocks(), [&](int64_t block, int) {
      const int64_t begin = block * kBlockRows, n = BlockRows(block);
      auto o = out.narrow(0, begin, n);
      at::addmm_out(o, bias, x.narrow(0, begin, n), wt);
      if (per_block) per_block(begin, n);
    });
  }

  void Attend(const std::vector<AttentionJob>& jobs, int64_t heads) {
    std::vector<AttentionTile> tiles;
    for (size_t j = 0; j < jobs.size(); ++j) {
      const int64_t lq = jobs[j].q.size(0);
      for (int64_t r = 0; r < lq; r += kTileRows) {
        tiles.push_back({static_cast<int>(j), r, std::min(kTileRows, lq - r)});
      }
    }
    pool->Run(static_cast<int64_t>(tiles.size()), [&](int64_t t, int worker) {
      const AttentionTile& tile = tiles[t];
      const AttentionJob& job = jobs[tile.job];
      const int64_t keys = job.k.size(0), dh = job.q.size(1) / heads;
      // Contiguous [rows, keys]: LibTorch 1.13's softmax out= writes strided outputs wrongly.
      auto s = scores[worker].narrow(0, 0, tile.rows * keys).view({tile.rows, keys});
      const auto q = job.q.narrow(0, tile.row0, tile.rows);
      const auto out = job.out.narrow(0, tile.row0, tile.rows);
      for (int64_t h = 0; h < heads; ++h) {
        at::addmm_out(s, s, q.narrow(1, h * dh, dh), job.k.narrow(1, h * dh, dh).t(),
                      /*beta=*/0, /*alpha=*/job.scale);
        if (job.prior.defined()) s.mul_(job.prior.narrow(0, tile.row0, tile.rows));
        if (job.bias.defined()) s.add_(job.bias);
        at::_softmax_out(s, s, 1, false);
        if (job.attention.defined()) {
          job.attention.narrow(0, tile.row0, tile.rows).add_(s, 1.0 / heads);
        }
        auto o = out.narrow(1, h * dh, dh);
        at::mm_out(o, s, job.v.narrow(1, h * dh, dh));
      }
    });
  }

  // X = X + ffn([X, ctx Wo^T + bo]), by row blocks.
  void Ffn(const torch::nn::Linear& out_proj, const torch::nn::Sequential& ffn) {
    const auto& l0 = *ffn->ptr<torch::nn::LinearImpl>(0);
    const auto& norm = *ffn->ptr<torch::nn::LayerNormImpl>(1);
    const auto& l3 = *ffn->ptr<torch::nn::LinearImpl>(3);
    const auto x = X.view({B * L, d}), c = ctx.view({B * L, d});
    const auto wo = out_proj->weight.t(), w0 = l0.weight.t(), w3 = l3.weight.t();
    const double eps = norm.options.eps();
    pool->Run(Blocks(), [&](int64_t block, int worker) {
      const int64_t begin = block * kBlockRows, n = BlockRows(block);
      auto rows = x.narrow(0, begin, n);
      auto in = ffn_in[worker].narrow(0, 0, n), hidden = ffn_hidden[worker].narrow(0, 0, n);
      auto mean = ffn_mean[worker].narrow(0, 0, n), rstd = ffn_rstd[worker].narrow(0, 0, n);
      in.narrow(1, 0, d).copy_(rows);
      auto message = in.narrow(1, d, d);
      at::addmm_out(message, out_proj->bias, c.narrow(0, begin, n), wo);
      at::addmm_out(hidden, l0.bias, in, w0);
      at::native_layer_norm_out(in, mean, rstd, hidden, {2 * d}, norm.weight, norm.bias, eps);
      at::gelu_(in);
      rows.addmm_(in, w3).add_(l3.bias);
    });
  }

  void Self(SelfBlockImpl& block) {
    const int64_t H = block.num_heads_, dh = block.head_dim_;
    // Released rows are interleaved (h * 3dh + j * 3 + c); take them as [q | k | v] blocks
    // of feature h * dh + j.
    const auto order = torch::arange(3 * d, torch::TensorOptions().dtype(torch::kLong))
                           .view({H, dh, 3})
                           .permute({2, 0, 1})
                           .reshape({-1});
    const auto weight = block.Wqkv->weight.index_select(0, order);
    const auto bias = block.Wqkv->bias.index_select(0, order);
    const auto all = qkv.view({B * L, 3 * d});
    const auto enc = encoding.defined() ? encoding.view({B * L, 1, dh}) : torch::Tensor();
    Project(weight, bias, 3 * d, [&](int64_t begin, int64_t n) {
      if (!enc.defined()) return;
      const auto rows = all.narrow(0, begin, n);
      const auto e = enc.narrow(0, begin, n);
      rows.narrow(1, 0, d).view({n, H, dh}).add_(e);
      rows.narrow(1, d, d).view({n, H, dh}).add_(e);
    });
    const auto q = qkv.narrow(2, 0, d), k = qkv.narrow(2, d, d), v = qkv.narrow(2, 2 * d, d);
    std::vector<AttentionJob> jobs;
    for (int64_t b = 0; b < B; ++b) {
      for (int view = 0; view < 2; ++view) {
        AttentionJob job;
        job.q = Rows(q, b, view);
        job.k = Rows(k, b, view);
        job.v = Rows(v, b, view);
        job.bias = Bias(b, view);
        job.out = Rows(ctx, b, view);
        job.scale = 1.0 / std::sqrt(double(dh));
        jobs.push_back(job);
      }
    }
    Attend(jobs, H);
    Ffn(block.out_proj, block.ffn);
  }

  void Cross(CrossBlockImpl& block, torch::Tensor* attention01) {
    const int64_t H = block.num_heads_, dh = block.head_dim_;
    // to_qk and to_v in one product: [a | b] per token, a scaled by dh^-1/4.
    const auto weight = torch::cat({block.to_qk->weight, block.to_v->weight}, 0);
    const auto bias = torch::cat({block.to_qk->bias, block.to_v->bias}, 0);
    const auto all = qkv.view({B * L, 3 * d});
    const double scale = std::pow(double(dh), -0.25);
    Project(weight, bias, 2 * d,
            [&](int64_t begin, int64_t n) { all.narrow(0, begin, n).narrow(1, 0, d).mul_(scale); });
    const auto a = qkv.narrow(2, 0, d), values = qkv.narrow(2, d, d);
    if (attention01) *attention01 = torch::zeros({B, M, N}, X.options());
    std::vector<AttentionJob> jobs;
    for (int64_t b = 0; b < B; ++b) {
      for (int view = 0; view < 2; ++view) {
        const int other = 1 - view;
        AttentionJob job;
        job.q = Rows(a, b, view);
        job.k = Rows(a, b, other);
        job.v = Rows(values, b, other);
        if (prior.defined()) job.prior = view == 0 ? prior[b] : prior_t[b];
        job.bias = Bias(b, other);
        job.out = Rows(ctx, b, view);
        if (attention01 && view == 0) job.attention = (*attention01)[b];
        jobs.push_back(job);
      }
    }
    Attend(jobs, H);
    Ffn(block.to_out, block.ffn);
  }
};

namespace {

bool UseFusedPath(const torch::Tensor& x) {
  return !torch::GradMode::is_enabled() && x.device().is_cpu() &&
         x.scalar_type() == torch::kFloat32;
}

torch::Tensor KeyBias(const torch::Tensor& mask) {
  return torch::zeros(mask.sizes(), torch::kFloat32).masked_fill_(~mask, kMaskedLogit);
}

}  // namespace

// One layer: a self block, then a guided cross block (or a second self block when the
// cross-attention ablation is on), registered as `self_attn` and `cross_attn`.
struct SRPoseImpl::Layer : torch::nn::Module {
  Layer(const ModelOptions& o) {
    self_attn = register_module("self_attn", SelfBlock(o.d_model, o.num_heads));
    if (o.cross_attention) {
      cross_attn =
          register_module("cross_attn", CrossBlock(o.d_model, o.num_heads, o.cross_init_logit));
    } else {
      second_self = register_module("cross_attn", SelfBlock(o.d_model, o.num_heads));
    }
  }

  // The plain formulation: x = {x0, x1} in, updated tokens out.
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& x0, const torch::Tensor& x1,
                                                  const torch::Tensor& e0, const torch::Tensor& e1,
                                                  const torch::Tensor& prior,
                                                  const torch::Tensor& mask0,
                                                  const torch::Tensor& mask1,
                                                  torch::Tensor* attention01) {
    auto y0 = self_attn(x0, e0, mask0);
    auto y1 = self_attn(x1, e1, mask1);
    if (cross_attn) return cross_attn->forward(y0, y1, prior, mask0, mask1, attention01);
    return {second_self(y0, e0, mask0), second_self(y1, e1, mask1)};
  }

  SelfBlock self_attn{nullptr}, second_self{nullptr};
  CrossBlock cross_attn{nullptr};
};

namespace {

using torch::autograd::variable_list;
using SegmentFn = std::function<variable_list(const variable_list&)>;

// Backward of a segment run without autograd: reruns it on its saved inputs with autograd
// on, back-propagates the incoming gradients through the rerun (which accumulates the
// parameters' .grad) and returns the inputs' gradients along the segment's edges.
class RecomputeBackward : public torch::autograd::Node {
 public:
  RecomputeBackward(SegmentFn fn, const variable_list& inputs) : fn_(std::move(fn)) {
    for (const auto& t : inputs) {
      needs_grad_.push_back(t.defined() && t.requires_grad());
      inputs_.push_back(t.defined() ? t.detach() : t);
    }
  }

  variable_list apply(variable_list&& grads) override {
    SRPOSE_CHECK(fn_,
                 "a recomputed layer was back-propagated twice (retain_graph is not supported)");
    variable_list inputs;
    for (size_t i = 0; i < inputs_.size(); ++i) {
      inputs.push_back(needs_grad_[i] ? inputs_[i].detach().requires_grad_(true) : inputs_[i]);
    }
    variable_list roots, root_grads;
    {
      torch::AutoGradMode grad_on(true);
      const variable_list outputs = fn_(inputs);
      for (size_t k = 0; k < outputs.size(); ++k) {
        if (grads[k].defined() && outputs[k].requires_grad()) {
          roots.push_back(outputs[k]);
          root_grads.push_back(grads[k]);
        }
      }
      if (!roots.empty()) torch::autograd::backward(roots, root_grads);
    }
    variable_list result;
    for (size_t i = 0; i < inputs.size(); ++i) {
      result.push_back(needs_grad_[i] ? inputs[i].grad() : torch::Tensor());
    }
    fn_ = nullptr;  // the segment's inputs and graph are released with the node's work done
    inputs_.clear();
    return result;
  }

 private:
  SegmentFn fn_;
  variable_list inputs_;
  std::vector<bool> needs_grad_;
};

// Runs fn(inputs) without keeping its activations (called with autograd on); the outputs'
// history is one RecomputeBackward node (attached even when no input needs a gradient,
// since the segment's own parameters do).
variable_list RunRecomputed(const SegmentFn& fn, const variable_list& inputs) {
  variable_list outputs;
  {
    torch::NoGradGuard no_grad;
    outputs = fn(inputs);
  }
  std::shared_ptr<RecomputeBackward> node(new RecomputeBackward(fn, inputs),
                                          torch::autograd::deleteNode);
  node->set_next_edges(torch::autograd::collect_next_edges(inputs));
  for (auto& out : outputs) torch::autograd::set_history(out, node);
  return outputs;
}

}  // namespace

SRPoseImpl::SRPoseImpl(const ModelOptions& options, int descriptor_dim)
    : options_(options), descriptor_dim_(descriptor_dim) {
  options_.Check();
  SRPOSE_CHECK(descriptor_dim > 0, "model: descriptor width must be positive, got ",
               descriptor_dim);
  options_.descriptor_dim = descriptor_dim;
  const int d = options_.d_model;
  posenc = register_module("posenc", nn::Linear(2, options_.head_dim()));
  if (options_.token_position) token_posenc = register_module("token_posenc", nn::Linear(2, d));
  if (descriptor_dim != d)
    input_proj = register_module("input_proj", nn::Linear(descriptor_dim, d));
  transformers = register_module("transformers", nn::ModuleList());
  for (int l = 0; l < options_.n_layers; ++l)
    transformers->push_back(std::make_shared<Layer>(options_));
  rotation_regressor = register_module("rotation_regressor", MakeHead(d, 6));
  translation_regressor = register_module("translation_regressor", MakeHead(d, 3));
}

torch::Tensor SRPoseImpl::Calibrate(const torch::Tensor& keypoints, const torch::Tensor& K,
                                    const torch::Tensor& image_size) const {
  if (!options_.intrinsic_calibration) {
    return keypoints * (2.0 / image_size.unsqueeze(1).to(keypoints.dtype())) - 1.0;
  }
  // p = (K^-1 [x, y, 1])[0:2]; K's last row is (0, 0, 1), so no division.
  const auto Kinv = torch::inverse(K);
  const auto A = Kinv.narrow(1, 0, 2).narrow(2, 0, 2);
  const auto c = Kinv.narrow(1, 0, 2).select(2, 2);
  return torch::matmul(keypoints, A.transpose(1, 2)) + c.unsqueeze(1);
}

void SRPoseImpl::RunLayers(torch::Tensor& x0, torch::Tensor& x1, const torch::Tensor& e0,
                           const torch::Tensor& e1, const torch::Tensor& prior,
                           const torch::Tensor& mask0, const torch::Tensor& mask1,
                           bool want_attention, PoseOutput* out) {
  const bool recompute = recompute_layers_ && torch::GradMode::is_enabled();
  for (size_t l = 0; l < transformers->size(); ++l) {
    const auto layer = transformers->ptr<Layer>(l);
    const bool attention = want_attention && l + 1 == transformers->size();
    if (recompute && !attention) {
      // The node holds the layer, so the graph stays valid if the caller drops the model.
      const variable_list y = RunRecomputed(
          [layer](const variable_list& v) {
            const auto [y0, y1] = layer->forward(v[0], v[1], v[2], v[3], v[4], v[5], v[6], nullptr);
            return variable_list{y0, y1};
          },
          {x0, x1, e0, e1, prior, mask0, mask1});
      x0 = y[0];
      x1 = y[1];
    } else {
      std::tie(x0, x1) = layer->forward(x0, x1, e0, e1, prior, mask0, mask1,
                                        attention ? &out->cross_attention01 : nullptr);
    }
  }
}

PoseOutput SRPoseImpl::forward(const PoseInput& in, bool want_attention) {
  CheckPoseInput(in, descriptor_dim_, options_.object_task(), !options_.intrinsic_calibration);
  auto kpts0 = in.keypoints0, desc0 = in.descriptors0;
  const auto& kpts1 = in.keypoints1;
  const auto& desc1 = in.descriptors1;
  torch::Tensor mask0 = in.mask0, mask1 = in.mask1;
  const int64_t B = kpts0.size(0), M = kpts0.size(1);

  torch::Tensor prior;  // S = (cos + 1) / 2 from the raw descriptors
  if (options_.guidance || options_.object_task()) {
    // Clamped norms: batch padding and the object prompt's zeroed keypoint have zero
    // descriptors, which must give S = 1/2 (masked anyway), not NaN.
    const auto n0 = desc0 / desc0.norm(2, -1, true).clamp_min(1e-12);
    const auto n1 = desc1 / desc1.norm(2, -1, true).clamp_min(1e-12);
    prior = (torch::matmul(n0, n1.transpose(1, 2)) + 1.0) / 2.0;
  }

  PoseOutput out;
  out.index0 = torch::arange(M, torch::TensorOptions().dtype(torch::kLong).device(kpts0.device()))
                   .unsqueeze(0)
                   .expand({B, M});
  if (options_.object_task()) {
    // Released quirk: keypoint 0 of view 0 is zeroed (descriptor, position, row of S) and
    // doubles as the padding entry.
    kpts0 = kpts0.clone();
    desc0 = desc0.clone();
    prior = prior.clone();
    kpts0.select(1, 0).zero_();
    desc0.select(1, 0).zero_();
    prior.select(1, 0).zero_();
    const auto x = kpts0.select(2, 0), y = kpts0.select(2, 1);
    const auto box = in.bbox0.to(kpts0.dtype());
    auto inside = (x >= box.select(1, 0).unsqueeze(1)) & (x <= box.select(1, 2).unsqueeze(1)) &
                  (y >= box.select(1, 1).unsqueeze(1)) & (y <= box.select(1, 3).unsqueeze(1));
    if (mask0.defined()) inside = inside & mask0;
    const auto counts = inside.sum(1);
    const int64_t kept = std::max<int64_t>(1, counts.max().item<int64_t>());
    // A stable sort puts the kept keypoints first, in their original order.
    const auto order = std::get<1>(torch::sort((~inside).to(torch::kInt), true, 1, false));
    const auto valid = torch::arange(kept, counts.options()).unsqueeze(0) < counts.unsqueeze(1);
    const auto index =
        torch::where(valid, order.narrow(1, 0, kept), torch::zeros_like(valid, torch::kLong));
    kpts0 = kpts0.gather(1, index.unsqueeze(-1).expand({B, kept, 2}));
    desc0 = desc0.gather(1, index.unsqueeze(-1).expand({B, kept, desc0.size(2)}));
    prior = prior.gather(1, index.unsqueeze(-1).expand({B, kept, prior.size(2)}));
    mask0 = valid;
    out.index0 = index;
  }
  if (!options_.guidance) prior = torch::Tensor();

  const auto p0 = Calibrate(kpts0, in.intrinsics0, in.image_size0);
  const auto p1 = Calibrate(kpts1, in.intrinsics1, in.image_size1);
  torch::Tensor e0, e1;
  if (options_.position_encoding) {
    e0 = posenc(p0);
    e1 = posenc(p1);
  }
  auto x0 = input_proj ? input_proj(desc0) : desc0;
  auto x1 = input_proj ? input_proj(desc1) : desc1;
  if (token_posenc) {
    x0 = x0 + token_posenc(p0);
    x1 = x1 + token_posenc(p1);
  }
  if (UseFusedPath(x0) && UseFusedPath(x1) && (!e0.defined() || UseFusedPath(e0))) {
    ScopedSingleThreadBlas single_thread_blas;
    FusedInference f;
    f.B = B;
    f.M = x0.size(1);
    f.N = x1.size(1);
    f.L = f.M + f.N;
    f.d = options_.d_model;
    f.X = torch::cat({x0, x1}, 1);
    if (e0.defined()) f.encoding = torch::cat({e0, e1}, 1);
    if (mask0.defined() || mask1.defined()) {
      const auto all0 = torch::ones({B, f.M}, torch::kBool),
                 all1 = torch::ones({B, f.N}, torch::kBool);
      f.key_bias =
          KeyBias(torch::cat({mask0.defined() ? mask0 : all0, mask1.defined() ? mask1 : all1}, 1));
    }
    if (prior.defined()) {
      f.prior = prior.contiguous();
      f.prior_t = prior.transpose(1, 2).contiguous();
    }
    const int workers = std::max(1, Threads());
    f.pool = &TaskPool::Get(workers);
    f.qkv = torch::empty({B, f.L, 3 * f.d}, f.X.options());
    f.ctx = torch::empty({B, f.L, f.d}, f.X.options());
    f.ffn_in = torch::empty({workers, kBlockRows, 2 * f.d}, f.X.options());
    f.ffn_hidden = torch::empty({workers, kBlockRows, 2 * f.d}, f.X.options());
    f.ffn_mean = torch::empty({workers, kBlockRows, 1}, f.X.options());
    f.ffn_rstd = torch::empty({workers, kBlockRows, 1}, f.X.options());
    f.scores = torch::empty({workers, kTileRows * std::max(f.M, f.N)}, f.X.options());
    for (size_t l = 0; l < transformers->size(); ++l) {
      auto& layer = *transformers->ptr<Layer>(l);
      f.Self(*layer.self_attn);
      if (layer.cross_attn) {
        const bool last = l + 1 == transformers->size();
        f.Cross(*layer.cross_attn, want_attention && last ? &out.cross_attention01 : nullptr);
      } else {
        f.Self(*layer.second_self);
      }
    }
    x0 = f.X.narrow(1, 0, f.M);
    x1 = f.X.narrow(1, f.M, f.N);
  } else {
    RunLayers(x0, x1, e0, e1, prior, mask0, mask1, want_attention, &out);
  }
  const auto pooled = torch::cat({MaskedMean(x0, mask0), MaskedMean(x1, mask1)}, -1);
  out.rotation = geometry::Rotation6dToMatrix(rotation_regressor->forward(pooled));
  out.translation = translation_regressor->forward(pooled);
  out.valid0 = mask0.defined()
                   ? mask0
                   : torch::ones({B, kpts0.size(1)},
                                 torch::TensorOptions().dtype(torch::kBool).device(kpts0.device()));
  return out;
}

}  // namespace srpose
