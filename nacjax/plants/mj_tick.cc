// One control tick of MuJoCo C as an XLA FFI handler: the physics of
// nacjax.plants.mujoco_c without a call back into Python.
//
// The words of each rollout: the float64 full physics state as uint32 words, then
// the float32 fields of nacjax.plants.tick_layout (tick_layout.h, generated from it
// at build time: kIn... and kOut... give each field's offset). The result is the
// state after the tick's substeps, then qpos, qvel and the bias force of the last
// substep (with the drive, the one its feedforward knows: DriveBias). The work is the
// Python path's, step for step: each rollout's own model, its fields written where
// they changed, mj_setState, the command held, friction from each substep's velocity,
// mj_step, mj_getState.
//
// With the drive (attribute drive = 1; nacjax.plants.drive) the input goes on with
// the drive's parameters and state, and the output with its new setpoint, integral
// and motor: per substep the drive_substep of drive.py turns the command into the
// motor position on the spring and a joint torque, in double.
//
// A pool (nacjax_pool_new) holds the models and data of one plant file; the
// handler gets its number as an attribute (a number, not an address, so that the
// same program traced again in another process is the same program to XLA's
// compilation cache; the number means that process's pool of the plant it traced).
// A batch is split over XLA's intra-op thread pool: rollouts claimed one at a time,
// one mjData per worker.

#include <mujoco/mujoco.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <vector>

#include "tick_layout.h"
#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

constexpr int kSpec = mjSTATE_FULLPHYSICS;

struct Pool {
  const mjModel* base = nullptr;
  int n = 0;      // joints (nq = nv = nu)
  int words = 0;  // uint32 words of the state
  std::vector<mjModel*> models;            // one per rollout
  std::vector<std::vector<float>> fields;  // the fields each model holds
  std::vector<mjData*> datas;              // one per worker of a batch
  std::mutex lock;
};

// x: the float32 words after the state
void WriteFields(mjModel* m, const float* x, int n, int body) {
  for (int j = 0; j < n; ++j) {
    const double k = x[kInStiffness(n) + j];
    m->actuator_gainprm[j * mjNGAIN] = k;
    m->actuator_biasprm[j * mjNBIAS + 1] = -k;
    m->dof_damping[j] = x[kInDamping(n) + j];
  }
  if (body >= 0) {
    m->body_mass[body] = x[kInPayload(n)];
    for (int c = 0; c < 3; ++c) m->body_inertia[3 * body + c] = x[kInPayload(n) + 1 + c];
  }
}

// friction_torque of nacjax.plants.friction, in double as the NumPy path
void Friction(const float* fr, const double* v, double* tau, int n) {
  for (int j = 0; j < n; ++j) {
    const double b = fr[j], fc = fr[n + j], fs = fr[2 * n + j];
    const double vs = fr[3 * n + j], ve = fr[4 * n + j];
    const double r = v[j] / vs;
    const double level = fc + (fs - fc) * std::exp(-(r * r));
    tau[j] = -(b * v[j] + level * std::tanh(v[j] / ve));
  }
}

// One physics step of the drive (drive.py, drive_substep) for substep k: the motor
// position for the spring into ctrl, damping across the spring and the drive's
// losses added to qfrc_applied. dv: the drive's parameters, ds: its state (setpoint,
// integral, motor, last command; updated), bias: the bias force for this substep.
// x: the float32 words after the state (command, stiffness, the drive's parameters).
void DriveSubstep(const float* x, double* ds, const double* bias, int k, double dt, int n,
                  mjData* d) {
  const float *rate = x + kInRateLimit(n), *tau = x + kInServoTau(n);
  const float *ki = x + kInServoKi(n), *damping = x + kInSpringDamping(n);
  const float *losses = x + kInLosses(n), *command = x + kInCommand(n);
  const float* kp = x + kInStiffness(n);
  const double latency = x[kInLatencyGravityFf(n)];
  const double gravity_ff = x[kInLatencyGravityFf(n) + 1];
  double *setpoint = ds, *integral = ds + n, *motor = ds + 2 * n;
  const double* last = ds + 3 * n;
  double loss[64];
  Friction(losses, d->qvel, loss, n);
  for (int j = 0; j < n; ++j) {
    const double u = k < latency ? last[j] : static_cast<double>(command[j]);
    double p = u;
    if (std::isfinite(rate[j])) {
      const double step = rate[j] * dt;
      p = setpoint[j] + std::min(std::max(u - setpoint[j], -step), step);
    }
    integral[j] += ki[j] * dt * (p - d->qpos[j]);
    const double target = p + integral[j] + gravity_ff * bias[j] / kp[j];
    double m = target;
    if (tau[j] > 0) m = motor[j] - std::expm1(-dt / std::max<double>(tau[j], 1e-12)) * (target - motor[j]);
    d->qfrc_applied[j] += damping[j] * ((m - motor[j]) / dt - d->qvel[j]) + loss[j];
    d->ctrl[j] = m;
    setpoint[j] = p;
    motor[j] = m;
  }
}

// The bias force the drive's feedforward knows after a step (step.py, drive_bias):
// the arm's own at the state the step started from (velocity qvel), by mj_rne again
// on the step's kinematics with the payload body's composite inertia zeroed; where
// the payload is massless, qfrc_bias itself.
void DriveBias(const mjModel* m, mjData* d, int body, const double* qvel, double* out) {
  if (body < 0 || m->body_mass[body] == 0) {
    mju_copy(out, d->qfrc_bias, m->nv);
    return;
  }
  mjtNum inertia[10], velocity[64];
  mju_copy(inertia, d->cinert + 10 * body, 10);
  mju_copy(velocity, d->qvel, m->nv);
  mju_zero(d->cinert + 10 * body, 10);
  mju_copy(d->qvel, qvel, m->nv);
  mj_rne(m, d, 0, out);
  mju_copy(d->cinert + 10 * body, inertia, 10);
  mju_copy(d->qvel, velocity, m->nv);
}

void OneTick(Pool* p, int i, mjData* d, int body, int n_sub, bool drive, const uint32_t* in,
             uint32_t* out) {
  const int n = p->n, w = p->words;
  const float* x = reinterpret_cast<const float*>(in + w);
  const float* f = x + kInStiffness(n);  // the model fields, stiffness to friction
  const int nf = kInBias(n) - kInStiffness(n);
  std::vector<float>& held = p->fields[i];
  if (held.size() != static_cast<size_t>(nf) ||
      std::memcmp(held.data(), f, nf * sizeof(float)) != 0) {
    WriteFields(p->models[i], x, n, body);
    held.assign(f, f + nf);
  }
  const mjModel* m = p->models[i];
  double state[4096];
  std::vector<double> big;
  double* s = state;
  if (w / 2 > 4096) {
    big.resize(w / 2);
    s = big.data();
  }
  std::memcpy(s, in, w * sizeof(uint32_t));
  mj_setState(m, d, s, kSpec);
  for (int j = 0; j < n; ++j) d->ctrl[j] = x[kInCommand(n) + j];
  const float* fr = x + kInFriction(n);  // viscous, Coulomb, static, Stribeck, smoothing
  bool rubbing = false;
  for (int j = 0; j < 3 * n; ++j) rubbing |= fr[j] != 0.0f;
  double bias[64];  // the drive's: DriveBias of the last substep
  if (drive) {
    double ds[4 * 64];  // setpoint, integral, motor, last command
    for (int j = 0; j < 4 * n; ++j) ds[j] = x[kInSetpoint(n) + j];
    for (int j = 0; j < n; ++j) bias[j] = x[kInBias(n) + j];
    for (int k = 0; k < n_sub; ++k) {
      if (rubbing) {
        Friction(fr, d->qvel, d->qfrc_applied, n);
      } else {
        mju_zero(d->qfrc_applied, m->nv);
      }
      DriveSubstep(x, ds, bias, k, m->opt.timestep, n, d);
      double qvel[64];
      mju_copy(qvel, d->qvel, m->nv);
      mj_step(m, d);
      DriveBias(m, d, body, qvel, bias);
    }
    float* dout = reinterpret_cast<float*>(out + w) + kOutSetpoint(n);
    for (int j = 0; j < 3 * n; ++j) dout[j] = static_cast<float>(ds[j]);  // to the motor
  } else if (rubbing) {
    for (int k = 0; k < n_sub; ++k) {
      Friction(fr, d->qvel, d->qfrc_applied, n);
      mj_step(m, d);
    }
  } else {
    mju_zero(d->qfrc_applied, m->nv);
    for (int k = 0; k < n_sub; ++k) mj_step(m, d);
  }
  mj_getState(m, d, s, kSpec);
  std::memcpy(out, s, w * sizeof(uint32_t));
  float* q = reinterpret_cast<float*>(out + w);
  const double* bias_out = drive ? bias : d->qfrc_bias;
  for (int j = 0; j < n; ++j) {
    q[kOutQpos(n) + j] = static_cast<float>(d->qpos[j]);
    q[kOutQvel(n) + j] = static_cast<float>(d->qvel[j]);
    q[kOutBias(n) + j] = static_cast<float>(bias_out[j]);
  }
}

std::mutex pools_lock;
std::vector<Pool*> pools;

ffi::Error Tick(ffi::ThreadPool thread_pool, ffi::Buffer<ffi::U32> words,
                ffi::ResultBuffer<ffi::U32> result, int64_t pool, int64_t body,
                int64_t n_sub, int64_t drive) {
  Pool* p = nullptr;
  {
    std::lock_guard<std::mutex> g(pools_lock);
    if (pool >= 0 && pool < static_cast<int64_t>(pools.size())) p = pools[pool];
  }
  if (p == nullptr) return ffi::Error::InvalidArgument("nacjax_mj_tick: no such pool");
  const int n = p->n, w = p->words;
  if (n > 64) return ffi::Error::InvalidArgument("nacjax_mj_tick: more than 64 joints");
  const int64_t width_in = w + kInWidth(n, drive != 0);
  const int64_t width_out = w + kOutWidth(n, drive != 0);
  auto dims = words.dimensions();
  if (dims.size() == 0 || dims.back() != width_in) {
    return ffi::Error::InvalidArgument("nacjax_mj_tick: words of the wrong width");
  }
  const int64_t batch = words.element_count() / width_in;
  std::lock_guard<std::mutex> guard(p->lock);
  while (static_cast<int64_t>(p->models.size()) < batch) {
    p->models.push_back(mj_copyModel(nullptr, p->base));
    p->fields.emplace_back();
  }
  const uint32_t* in = words.typed_data();
  uint32_t* out = result->typed_data();
  const int64_t helpers =
      std::min<int64_t>(batch, std::max<int64_t>(1, thread_pool.num_threads())) - 1;
  while (static_cast<int64_t>(p->datas.size()) < helpers + 1) {
    p->datas.push_back(mj_makeData(p->base));
  }
  // Rollouts are claimed one at a time by this thread and by helpers on XLA's pool.
  // This thread waits only for rollouts a helper has claimed, so a helper that never
  // gets a thread costs nothing; the shared state outlives a helper that starts late.
  struct Work {
    std::atomic<int64_t> next{0};
    std::atomic<int> worker{0};
    int64_t done = 0;
    std::mutex lock;
    std::condition_variable finished;
  };
  auto work = std::make_shared<Work>();
  // Claims and steps rollouts until none is left; the worker's mjData is looked up
  // only once it holds a claim (the call is then still running, and p->datas fixed).
  auto drain = [p, in, out, batch, width_in, width_out, body, n_sub, drive](Work& wk, int w) {
    int64_t mine = 0;
    for (int64_t i = wk.next++; i < batch; i = wk.next++, ++mine) {
      OneTick(p, static_cast<int>(i), p->datas[w], static_cast<int>(body),
              static_cast<int>(n_sub), drive != 0, in + i * width_in, out + i * width_out);
    }
    return mine;
  };
  for (int64_t h = 0; h < helpers; ++h) {
    thread_pool.Schedule([work, drain] {
      const int64_t mine = drain(*work, ++work->worker);  // datas[0]: the calling thread's
      if (mine == 0) return;
      std::lock_guard<std::mutex> g(work->lock);
      work->done += mine;
      work->finished.notify_one();
    });
  }
  const int64_t mine = drain(*work, 0);
  std::unique_lock<std::mutex> g(work->lock);
  work->done += mine;
  work->finished.wait(g, [&] { return work->done == batch; });
  return ffi::Error::Success();
}

}  // namespace

XLA_FFI_DEFINE_HANDLER_SYMBOL(NacjaxMjTick, Tick,
                              ffi::Ffi::Bind()
                                  .Ctx<ffi::ThreadPool>()
                                  .Arg<ffi::Buffer<ffi::U32>>()
                                  .Ret<ffi::Buffer<ffi::U32>>()
                                  .Attr<int64_t>("pool")
                                  .Attr<int64_t>("body")
                                  .Attr<int64_t>("n_sub")
                                  .Attr<int64_t>("drive"));

extern "C" {

// A new pool for the models of ``base`` (kept alive by the caller); its number.
int64_t nacjax_pool_new(const mjModel* base) {
  Pool* p = new Pool;
  p->base = base;
  p->n = base->nv;
  p->words = 2 * mj_stateSize(base, kSpec);
  std::lock_guard<std::mutex> g(pools_lock);
  pools.push_back(p);
  return static_cast<int64_t>(pools.size()) - 1;
}

}  // extern "C"
