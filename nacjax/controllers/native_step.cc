// One controller tick in C++: what Controller.step computes for a controller of
// make_controller (the PD baseline or the neural adaptive controller with its law,
// saturated, supervised, fault-guarded), for a real-time loop that cannot afford XLA's dispatch.
//
// nacjax.controllers.native is the Python side: it fills the spec (int32 words,
// named by native_spec.h, generated from native.SPEC when this file is built), the
// constants (float32: gains, law, limits), the regressor's weights (float32, the
// flat vector of RealtimeStep.flat_regressor; the spec holds each leaf's offset)
// and the state (â, a0, the last command, the supervisor's), and calls nacjax_control_tick once a
// tick. The arithmetic is the Python code's, operation for operation, in float32:
//   network   nacjax.networks.regressor (MIMO: fc1-fc3 on (θ, θ̇₂), then two 1×1
//             convolutions per joint on (h, θ̇₁, θ̈); SISO: three dense layers; the
//             two velocity orders averaged with symmetric_velocity; θ as the first
//             column with position_feature)
//   command   nacjax.controllers.adaptive.adaptive_command / pd_baseline.pd_command
//   law       nacjax.adaptation.laws: −P Yᵀ s, then the modifications in their order
//             (projection last), one Euler step where adaptation is on
//   guards    nacjax.controllers.guards.saturate, supervisor.supervised, fault_guard
// tanh is a rational fit (x P(x²) / Q(x²) on |x| ≤ 9, ±1 beyond; a weighted least-
// squares fit to float64's tanh, within 4e-7 of it in float32: tests/test_native_step.py)
// so that the compiler vectorises it.

#include <cmath>
#include <cstdint>
#include <cstring>

#include "native_spec.h"

namespace {

inline float fast_tanh(float x) {
  const float c = x < -9.0f ? -9.0f : (x > 9.0f ? 9.0f : x);
  const float u = c * c;
  const float p =
      ((((((-8.2923509e-14f * u + 5.1931473e-11f) * u - 2.0030599e-08f) * u + 1.1102096e-05f) *
             u +
         3.0986813e-03f) *
            u +
        1.3079189e-01f) *
           u +
       9.9999994e-01f);
  const float q = ((2.538640e-04f * u + 2.447387e-02f) * u + 4.641251e-01f) * u + 1.0f;
  const float t = c * p / q;
  return t < -1.0f ? -1.0f : (t > 1.0f ? 1.0f : t);  // (the fit overshoots by an ulp)
}

inline float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// activations in the order of nacjax.controllers.native.ACTIVATIONS
void activate(int kind, float* x, int size) {
  switch (kind) {
    case 0:
      for (int i = 0; i < size; ++i) x[i] = fast_tanh(x[i]);
      break;
    case 1:
      for (int i = 0; i < size; ++i) x[i] = x[i] > 0.0f ? x[i] : 0.0f;
      break;
    case 2:
      for (int i = 0; i < size; ++i) x[i] = x[i] > 0.0f ? x[i] : std::expm1(x[i]);
      break;
    case 3:  // gelu, tanh approximation (flax's default)
      for (int i = 0; i < size; ++i) {
        const float v = x[i];
        x[i] = 0.5f * v * (1.0f + std::tanh(0.7978845608f * (v + 0.044715f * v * v * v)));
      }
      break;
    case 4:
      for (int i = 0; i < size; ++i)
        x[i] = std::log1p(std::exp(-std::fabs(x[i]))) + (x[i] > 0.0f ? x[i] : 0.0f);
      break;
    case 5:
      for (int i = 0; i < size; ++i) x[i] = sigmoid(x[i]);
      break;
    case 6:
      for (int i = 0; i < size; ++i) x[i] = x[i] * sigmoid(x[i]);
      break;
  }
}

typedef float v8 __attribute__((vector_size(32), aligned(4)));  // 8 floats, unaligned

// y (R × out) = x (R × in) · W (in × out) + b, columns [j0, j0 + 16): R rows' 16
// columns kept in registers through the sum over in.
template <int R>
void dense_block(const float* x, int in, const float* W, const float* b, int out, float* y,
                 int j0) {
  v8 acc[R][2];
  for (int i = 0; i < R; ++i) {
    acc[i][0] = *reinterpret_cast<const v8*>(b + j0);
    acc[i][1] = *reinterpret_cast<const v8*>(b + j0 + 8);
  }
  for (int k = 0; k < in; ++k) {
    const v8 w0 = *reinterpret_cast<const v8*>(W + k * out + j0);
    const v8 w1 = *reinterpret_cast<const v8*>(W + k * out + j0 + 8);
    for (int i = 0; i < R; ++i) {
      const float xv = x[i * in + k];
      acc[i][0] += xv * w0;
      acc[i][1] += xv * w1;
    }
  }
  for (int i = 0; i < R; ++i) {
    *reinterpret_cast<v8*>(y + i * out + j0) = acc[i][0];
    *reinterpret_cast<v8*>(y + i * out + j0 + 8) = acc[i][1];
  }
}

template <int R>
void dense_rows(const float* x, int in, const float* W, const float* b, int out, float* y) {
  int j0 = 0;
  for (; j0 + 16 <= out; j0 += 16) dense_block<R>(x, in, W, b, out, y, j0);
  const int left = out - j0;  // the last columns (< 16), one sum each side by side
  for (int i = 0; i < R; ++i) {
    float acc[16];
    for (int j = 0; j < left; ++j) acc[j] = b[j0 + j];
    for (int k = 0; k < in; ++k) {
      const float xv = x[i * in + k];
      for (int j = 0; j < left; ++j) acc[j] += xv * W[k * out + j0 + j];
    }
    for (int j = 0; j < left; ++j) y[i * out + j0 + j] = acc[j];
  }
}

// y (rows × out) = x (rows × in) · W (in × out, flax's kernel layout) + b
void dense(const float* x, int rows, int in, const float* W, const float* b, int out, float* y) {
  int r = 0;
  for (; r + 4 <= rows; r += 4) dense_rows<4>(x + r * in, in, W, b, out, y + r * out);
  const float* xr = x + r * in;
  switch (rows - r) {
    case 3:
      dense_rows<3>(xr, in, W, b, out, y + r * out);
      break;
    case 2:
      dense_rows<2>(xr, in, W, b, out, y + r * out);
      break;
    case 1:
      dense_rows<1>(xr, in, W, b, out, y + r * out);
      break;
  }
}

bool finite(const float* x, int size) {
  for (int i = 0; i < size; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

// Y (n × N) at (θ̇₁, θ, θ̇₂, θ̈); the two velocity orders are the two rows of each
// layer's batch (one pass without symmetric_velocity). work: network_work floats.
void regressor(const int32_t* s, const float* w, const float* qd1, const float* q,
               const float* qd2, const float* qdd, float* Y, float* work) {
  const int n = s[kN], passes = s[kSymmetric] ? 2 : 1, act = s[kActivation];
  const int width = s[kWidth], cw = s[kConvWidth], F = s[kLayerFeatures], N = s[kFeatures];
  const float* mean = w + s[kMean];
  const float* std_ = w + s[kStd];
  const float* slots[2][4] = {{qd1, q, qd2, qdd}, {qd2, q, qd1, qdd}};
  float* x = work;  // (passes, 4, n) normalised inputs
  for (int p = 0; p < passes; ++p)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < n; ++j)
        x[(p * 4 + i) * n + j] = (slots[p][i][j] - mean[i * n + j]) / std_[i * n + j];
  float* h1 = x + passes * 4 * n;
  float* h2 = h1 + passes * width;
  float* y = h2 + passes * width;  // the layers' output, (passes, n, F)
  if (n == 1) {                    // SISO: dense 4 → width → width → F
    dense(x, passes, 4, w + s[kFc1Kernel], w + s[kFc1Bias], width, h1);
    activate(act, h1, passes * width);
    dense(h1, passes, width, w + s[kFc2Kernel], w + s[kFc2Bias], width, h2);
    activate(act, h2, passes * width);
    dense(h2, passes, width, w + s[kFc3Kernel], w + s[kFc3Bias], F, y);
    activate(act, y, passes * F);
  } else {  // MIMO
    float* in1 = y + passes * n * F;  // (passes, 2n): (θ, θ̇₂)
    for (int p = 0; p < passes; ++p) {
      std::memcpy(in1 + p * 2 * n, x + (p * 4 + 1) * n, sizeof(float) * 2 * n);
    }
    dense(in1, passes, 2 * n, w + s[kFc1Kernel], w + s[kFc1Bias], width, h1);
    activate(act, h1, passes * width);
    dense(h1, passes, width, w + s[kFc2Kernel], w + s[kFc2Bias], width, h2);
    activate(act, h2, passes * width);
    float* h3 = in1 + passes * 2 * n;  // (passes, n)
    dense(h2, passes, width, w + s[kFc3Kernel], w + s[kFc3Bias], n, h3);
    float* ch = h3 + passes * n;  // (passes · n, 3): (h_i, θ̇₁,ᵢ, θ̈_i)
    for (int p = 0; p < passes; ++p)
      for (int j = 0; j < n; ++j) {
        float* c = ch + (p * n + j) * 3;
        c[0] = h3[p * n + j];
        c[1] = x[(p * 4 + 0) * n + j];
        c[2] = x[(p * 4 + 3) * n + j];
      }
    float* c1 = ch + passes * n * 3;  // (passes · n, cw)
    dense(ch, passes * n, 3, w + s[kConv1Kernel], w + s[kConv1Bias], cw, c1);
    activate(act, c1, passes * n * cw);
    dense(c1, passes * n, cw, w + s[kConv2Kernel], w + s[kConv2Bias], F, y);
    activate(act, y, passes * n * F);
  }
  const int first = s[kPositionFeature] ? 1 : 0;
  for (int j = 0; j < n; ++j) {
    float* row = Y + j * N;
    if (first) row[0] = q[j];
    const float* a = y + j * F;
    if (passes == 2) {
      const float* b = y + (n + j) * F;
      for (int f = 0; f < F; ++f) row[first + f] = (a[f] + b[f]) / 2.0f;
    } else {
      std::memcpy(row + first, a, sizeof(float) * F);
    }
  }
}

// t clipped to [lower, upper] and to max_step from the last command sent
// (guards.saturate; NaN in, NaN out)
inline float clamp(float t, float last, float lower, float upper, float max_step) {
  float lo = last - max_step, hi = last + max_step;
  lo = std::isnan(lo) || std::isnan(lower) ? NAN : (lower > lo ? lower : lo);
  hi = std::isnan(hi) || std::isnan(upper) ? NAN : (upper < hi ? upper : hi);
  t = std::isnan(t) || std::isnan(lo) ? NAN : (t < lo ? lo : t);
  t = std::isnan(t) || std::isnan(hi) ? NAN : (t > hi ? hi : t);
  return t;
}

}  // namespace

extern "C" {

// The step's tanh on x (size floats) into y, for the tests.
void nacjax_tanh(const float* x, float* y, int64_t size) {
  for (int64_t i = 0; i < size; ++i) y[i] = fast_tanh(x[i]);
}

// Floats of work nacjax_control_tick needs for this spec.
int64_t nacjax_control_work(const int32_t* s) {
  const int64_t n = s[kN], N = s[kFeatures], p = 2;
  const int64_t net = p * 4 * n + 2 * p * s[kWidth] + p * n * s[kLayerFeatures] + p * 2 * n +
                      p * n + p * n * 3 + p * n * s[kConvWidth];
  return n * N + 3 * N + 8 * n + net;
}

// One tick. in: q, q̇, θ_d, θ̇_d, θ̈_d (each n), adapt (1: on); state: â (N), a0 (N),
// last command (n), the supervisor's tripped flag and ticks at a limit (2), updated in place; out: θ_m (n), saturation flags (n), fault bits.
void nacjax_control_tick(const int32_t* s, const float* c, const float* w, float* state,
                         const float* in, float* out, float* work) {
  const int n = s[kN], N = s[kFeatures];
  const float *q = in, *qd = in + n, *rq = in + 2 * n, *rqd = in + 3 * n, *rqdd = in + 4 * n;
  const bool on = in[5 * n] > 0.0f;
  float *a_hat = state, *a0 = state + N, *last = state + 2 * N;
  float *theta = out, *sat = out + n, *fault = out + 2 * n;
  float* Y = work;                    // (n, N)
  float* a_new = Y + n * N;           // (N)
  float* a_dot = a_new + N;           // (N)
  float* v = a_dot + N;               // (N)
  float* e = v + N;                   // (n) each: e, ė, s, θ̇_r, θ̈_r, command
  float *edot = e + n, *sv = edot + n, *qd_r = sv + n, *qdd_r = qd_r + n, *cmd = qdd_r + n;
  float* net = cmd + 2 * n;

  for (int j = 0; j < n; ++j) {
    e[j] = q[j] - rq[j];
    edot[j] = qd[j] - rqd[j];
  }
  std::memcpy(a_new, a_hat, sizeof(float) * N);
  if (s[kKind] == 0) {  // PD: θ_d − K₁ e − K₂ ė
    const float *k1 = c + s[kK1], *k2 = c + s[kK2];
    for (int j = 0; j < n; ++j) cmd[j] = rq[j] - k1[j] * e[j] - k2[j] * edot[j];
  } else {
    const float *lam = c + s[kLam], *ks = c + s[kKs], *k = c + s[kK], *phi = c + s[kPhi];
    for (int j = 0; j < n; ++j) {
      sv[j] = edot[j] + lam[j] * e[j];
      qd_r[j] = rqd[j] - lam[j] * e[j];
      qdd_r[j] = rqdd[j] - lam[j] * edot[j];
    }
    if (s[kForm] == 1)
      regressor(s, w, rqd, rq, rqd, rqdd, Y, net);
    else
      regressor(s, w, qd_r, q, qd, qdd_r, Y, net);
    for (int j = 0; j < n; ++j) {
      float ya = 0.0f;
      for (int f = 0; f < N; ++f) ya += Y[j * N + f] * a_hat[f];
      float sw;
      if (s[kSwitching] == 0)
        sw = k[j] * (sv[j] > 0.0f ? 1.0f : (sv[j] < 0.0f ? -1.0f : sv[j]));
      else {
        float r = sv[j] / phi[j];
        r = r < -1.0f ? -1.0f : (r > 1.0f ? 1.0f : r);
        sw = k[j] * r;
      }
      cmd[j] = ya - ks[j] * sv[j] - sw;
    }
    // the law: â̇ = −P Yᵀ s, then the modifications in order
    for (int f = 0; f < N; ++f) v[f] = 0.0f;
    for (int j = 0; j < n; ++j)
      for (int f = 0; f < N; ++f) v[f] += Y[j * N + f] * sv[j];
    const float* P = c + s[kP];
    if (s[kPKind] == 2) {
      for (int f = 0; f < N; ++f) {
        float acc = 0.0f;
        for (int g = 0; g < N; ++g) acc += P[f * N + g] * v[g];
        a_dot[f] = -acc;
      }
    } else {
      for (int f = 0; f < N; ++f) a_dot[f] = -((s[kPKind] == 1 ? P[f] : P[0]) * v[f]);
    }
    const float dt = c[s[kDt]];
    for (int m = 0; m < s[kModCount]; ++m) {
      const int mod = s[kMod0 + m];
      if (mod == 1) {  // normalised
        float yy = 0.0f;
        for (int i = 0; i < n * N; ++i) yy += Y[i] * Y[i];
        const float d = 1.0f + c[s[kGamma]] * yy;
        for (int f = 0; f < N; ++f) a_dot[f] = a_dot[f] / d;
      } else if (mod == 2) {  // σ-modification
        const float sigma = c[s[kSigma]];
        for (int f = 0; f < N; ++f) a_dot[f] = a_dot[f] - sigma * (a_hat[f] - a0[f]);
      } else if (mod == 3) {  // dead zone
        float ss = 0.0f;
        for (int j = 0; j < n; ++j) ss += sv[j] * sv[j];
        if (std::sqrt(ss) <= c[s[kDeadZone]])
          for (int f = 0; f < N; ++f) a_dot[f] = 0.0f;
      } else if (mod == 4) {  // projection onto ‖â − a0‖ ≤ radius
        const float radius = c[s[kRadius]];
        float tt = 0.0f;
        for (int f = 0; f < N; ++f) {
          v[f] = a_hat[f] + dt * a_dot[f] - a0[f];
          tt += v[f] * v[f];
        }
        const float norm = std::sqrt(tt);
        const float scale = norm > radius ? radius / (norm > 1e-30f ? norm : 1e-30f) : 1.0f;
        for (int f = 0; f < N; ++f) a_dot[f] = (a0[f] + scale * v[f] - a_hat[f]) / dt;
      }
    }
    for (int f = 0; f < N; ++f) a_new[f] = a_hat[f] + dt * (on ? a_dot[f] : 0.0f);
  }
  // saturation, from the last command sent
  const float *lower = c + s[kLower], *upper = c + s[kUpper], *max_step = c + s[kMaxStep];
  for (int j = 0; j < n; ++j) {
    const float t = s[kLimited] ? clamp(cmd[j], last[j], lower[j], upper[j], max_step[j]) : cmd[j];
    theta[j] = t;
    sat[j] = (t != cmd[j]) ? 1.0f : 0.0f;
  }
  int bits = 0;
  if (s[kSupervised]) {
    // the supervisor (controllers.supervisor): once |e| on a joint passes the bound or
    // the command has sat at a limit for that many ticks in a row, PD's command (clipped
    // alike) and â back to a0, from that tick on
    float* sup = state + 2 * N + n;  // tripped, ticks in a row at a limit
    bool at = false, away = false;
    for (int j = 0; j < n; ++j) {
      at = at || sat[j] > 0.0f;
      away = away || std::fabs(e[j]) > c[s[kSupBound]];
    }
    const float at_limit = at ? sup[1] + 1.0f : 0.0f;
    const bool tripped = sup[0] > 0.0f || away || at_limit >= c[s[kSupTicks]];
    if (tripped) {
      const float *k1 = c + s[kK1], *k2 = c + s[kK2];
      for (int j = 0; j < n; ++j) {
        const float pd = rq[j] - k1[j] * e[j] - k2[j] * edot[j];
        theta[j] = s[kLimited] ? clamp(pd, last[j], lower[j], upper[j], max_step[j]) : pd;
      }
      std::memcpy(a_new, a0, sizeof(float) * N);
      bits |= 16;
    }
    sup[0] = tripped ? 1.0f : 0.0f;
    sup[1] = at_limit;
  }
  bool keep = true;
  if (s[kGuarded]) {
    const bool meas_ok = finite(q, 2 * n), ref_ok = finite(rq, 3 * n);
    const bool cmd_ok = finite(theta, n);
    const bool a_ok = s[kKind] == 0 || finite(a_new, N);
    const bool inputs_ok = meas_ok && ref_ok, good = inputs_ok && cmd_ok;
    keep = good && a_ok;
    bits |= (meas_ok ? 0 : 1) | (ref_ok ? 0 : 2) | ((cmd_ok || !inputs_ok) ? 0 : 4) |
            ((a_ok || !good) ? 0 : 8);
    if (!good) {
      for (int j = 0; j < n; ++j) {
        float hold = last[j];
        if (s[kLimited]) {
          hold = hold < lower[j] ? lower[j] : hold;
          hold = hold > upper[j] ? upper[j] : hold;
        }
        theta[j] = hold;
        sat[j] = 1.0f;
      }
    }
  }
  if (keep) std::memcpy(a_hat, a_new, sizeof(float) * N);
  std::memcpy(last, theta, sizeof(float) * n);
  fault[0] = static_cast<float>(bits);
}

}  // extern "C"
