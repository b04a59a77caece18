/* One stride of the walker in compiled code: the 200 Hz gait state machine, its events and the
 * per-tick samples, calling MuJoCo's mj_step itself.
 *
 * The readable reference is gait/controller.py (GaitController.update) and the loop of
 * gait/walker.py (Walker._walk_one); this file does the same arithmetic in the same order on
 * the same doubles, so the two give bit-identical StrideRecords (tests/gait/test_stride_loop.py).
 * Compiled with -ffp-contract=off: a fused multiply-add would round differently from Python.
 *
 * Nothing here links against MuJoCo: mj_step and the address of mju_user_error are passed in
 * (the Python side reads them from the libmujoco the bindings loaded), and the structs' layout
 * comes from the headers of the MuJoCo version it was built against (gait/stride_loop.py checks
 * that version at import). A MuJoCo error inside a stride is caught here (mju_user_error
 * longjmps back) and returned as a message, which the Python side raises.
 */
#include <math.h>
#include <pthread.h>
#include <setjmp.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

typedef void (*ks_step_fn)(const mjModel*, mjData*);
typedef void (*ks_error_fn)(const char*);

/* Indices by side: 0 = left, 1 = right (gait.model.SIDES). Knee phases 0..3 = STF, STE, SWF,
 * SWE (gait.prosthesis.KneePhase); swing states 0..2 = FLEX, EXTEND, RETRACT
 * (gait.controller.SwingState); update() returns gait.controller.TickEvent's values. Field order
 * is mirrored in gait/stride_loop.py. */
typedef struct {
  /* addresses */
  int root_z_q, root_pitch_q, root_pitch_v, com_x, com_vx;
  int hip_q[2], hip_v[2], knee_q[2], touch[2], ankle_x[2], act_hip[2];
  int act_healthy_knee, act_healthy_ankle, act_prosthetic_knee;
  int prosthetic_knee_q, prosthetic_knee_v, prosthetic_ankle_q, prosthetic_touch;
  int prosthetic, healthy, has_knee;
  /* gait parameters (GaitParameters, scaled to the body) */
  double swing_flex_s, knee_extended_rad, balance_cd, balance_cv;
  double prosthetic_thigh_flex_rad, thigh_flex_rad, knee_swing_flex_rad;
  double thigh_extend_rad, knee_swing_extend_rad;
  double prosthetic_thigh_retract_rad, thigh_retract_rad, knee_swing_retract_rad;
  double hip_swing_kp, hip_swing_kd, torso_kp, torso_kd, torso_lean_rad;
  double load_s, knee_load_kp, knee_load_rad, knee_stance_kp, knee_stance_kd, knee_stance_rad;
  double knee_swing_kp, knee_swing_kd, ankle_kp, ankle_kd;
  double ankle_pushoff_rad, pushoff_start_s, ankle_stance_rad, pushoff_hold_s, ankle_swing_rad;
  double healthy_swing_time_scale;
  /* derived and module constants */
  double fall_z, swing_ab_s, swing_wait_s, swing_hip_kd_over_kp, torso_kd_over_kp;
  double contact_threshold_n, preswing_limit_nm;
  double fall_pitch_forward_rad, fall_pitch_backward_rad;
  double ste_onset_dorsiflexion_rad, peak_flexion_min_rad, swe_onset_rate_rad_s;
  /* the prosthetic knee's impedance per phase (set-points already in rad) */
  double knee_stiffness[4], knee_damping[4], knee_setpoint_rad[4];
  /* state */
  int stance, swing, knee_phase, swing_state, loaded, preswing;
  double step_start_s, duration_factor, speed_ref_m_s;
  double ste_onset_s, toe_off_s, swe_onset_s, setpoint_rad;
} ks_controller;

typedef struct {
  int nstep, capacity;
  int sample_q[4];   /* qpos addresses: prosthetic knee, healthy knee, prosthetic hip, healthy hip */
  int sample_touch[2]; /* sensordata: prosthetic, healthy */
  int sample_z[2];   /* flat geom_xpos addresses: heel z, toe z */
  double start_time, deadline;
  double* samples;   /* capacity x 8 */
  /* out */
  int n_ticks, fell;
  double healthy_hs_knee, healthy_hs_s;
  char error[512];
} ks_stride;

/* Each thread walking a compiled stride has its own way back; the process-wide mju_user_error
 * is set by the first thread to enter and restored by the last to leave. */
static _Thread_local jmp_buf ks_jump;
static _Thread_local int ks_inside;
static _Thread_local char ks_message[512];
static pthread_mutex_t ks_lock = PTHREAD_MUTEX_INITIALIZER;
static int ks_active;
static ks_error_fn ks_previous;

static void ks_on_error(const char* message) {
  if (ks_inside) {
    snprintf(ks_message, sizeof ks_message, "%s", message);
    longjmp(ks_jump, 1);
  }
  /* Another thread's MuJoCo call, outside any compiled stride: as the handler before ours. */
  if (ks_previous) {
    ks_previous(message);
  } else {
    fprintf(stderr, "MuJoCo error: %s\n", message);
    abort();
  }
}

static void ks_enter(ks_error_fn* user_error) {
  pthread_mutex_lock(&ks_lock);
  if (ks_active++ == 0) {
    ks_previous = *user_error;
    *user_error = ks_on_error;
  }
  pthread_mutex_unlock(&ks_lock);
  ks_inside = 1;
}

static void ks_leave(ks_error_fn* user_error) {
  ks_inside = 0;
  pthread_mutex_lock(&ks_lock);
  if (--ks_active == 0) *user_error = ks_previous;
  pthread_mutex_unlock(&ks_lock);
}

static void set_gains(const mjModel* m, int i, double kp, double kd) {
  m->actuator_gainprm[i * mjNGAIN] = kp;
  m->actuator_biasprm[i * mjNBIAS + 1] = -kp;
  m->actuator_biasprm[i * mjNBIAS + 2] = -kd;
}

static int swing_is_prosthetic(const ks_controller* c) { return c->swing == c->prosthetic; }

static void set_role_gains(const mjModel* m, const ks_controller* c) {
  set_gains(m, c->act_hip[c->stance], c->torso_kp, c->torso_kd);
  set_gains(m, c->act_hip[c->swing], c->hip_swing_kp, c->hip_swing_kd);
  if (c->stance == c->healthy) {
    set_gains(m, c->act_healthy_knee, c->knee_load_kp, c->knee_stance_kd);
  } else {
    set_gains(m, c->act_healthy_knee, c->knee_swing_kp, c->knee_swing_kd);
  }
  set_gains(m, c->act_healthy_ankle, c->ankle_kp, c->ankle_kd);
}

static void write_knee_gains(const mjModel* m, ks_controller* c) {
  if (!c->has_knee) return;
  int p = c->knee_phase;
  set_gains(m, c->act_prosthetic_knee, c->knee_stiffness[p], c->knee_damping[p]);
  c->setpoint_rad = c->knee_setpoint_rad[p];
}

static void reset_state(const mjModel* m, ks_controller* c, int stance, double time_s) {
  c->stance = stance;
  c->swing = 1 - stance;
  c->step_start_s = time_s;
  if (stance != c->prosthetic && c->knee_phase == 0) c->ste_onset_s = time_s;
  c->knee_phase = stance == c->prosthetic ? 0 : 1;
  c->swing_state = 0;
  c->loaded = 0;
  c->preswing = c->swing != c->prosthetic && isfinite(c->preswing_limit_nm);
  set_role_gains(m, c);
}

static void update_knee_phase(const mjModel* m, ks_controller* c, double time_s,
                              const double* qpos, const double* qvel, const double* sensor) {
  int phase = c->knee_phase;
  if (phase == 0) {
    if (qpos[c->prosthetic_ankle_q] <= c->ste_onset_dorsiflexion_rad ||
        sensor[c->prosthetic_touch] < c->contact_threshold_n)
      return;
    c->knee_phase = 1;
    c->ste_onset_s = time_s;
  } else if (phase == 1) {
    if (!(swing_is_prosthetic(c) && sensor[c->prosthetic_touch] < c->contact_threshold_n)) return;
    c->knee_phase = 2;
    c->toe_off_s = time_s;
  } else if (phase == 2) {
    if (!(qpos[c->prosthetic_knee_q] > c->peak_flexion_min_rad &&
          qvel[c->prosthetic_knee_v] < c->swe_onset_rate_rad_s))
      return;
    c->knee_phase = 3;
    c->swe_onset_s = time_s;
  } else {
    return;
  }
  write_knee_gains(m, c);
}

/* GaitController.update: 1 at a prosthetic heel strike, -1 for a fall, else 0. */
static int update(const mjModel* m, mjData* d, ks_controller* c, double time_s) {
  const double* qpos = d->qpos;
  const double* qvel = d->qvel;
  const double* sensor = d->sensordata;
  double* ctrl = d->ctrl;
  double pitch = qpos[c->root_pitch_q];
  double pitch_rate = qvel[c->root_pitch_v];
  if (qpos[c->root_z_q] < c->fall_z || pitch > c->fall_pitch_forward_rad ||
      pitch < -c->fall_pitch_backward_rad || pitch != pitch)
    return -1;
  double t = (time_s - c->step_start_s) / c->duration_factor;
  int event = 0;

  int swing_state = c->swing_state;
  double clock = swing_is_prosthetic(c) ? 1.0 : 1.0 / c->healthy_swing_time_scale;
  double t_swing = t * clock;
  if (swing_state == 0 && t_swing >= c->swing_flex_s) swing_state = 1;
  if (swing_state == 1 && t_swing >= c->swing_ab_s &&
      (qpos[c->knee_q[c->swing]] < c->knee_extended_rad || t_swing >= c->swing_wait_s))
    swing_state = 2;
  c->swing_state = swing_state;
  if (swing_state == 2 && sensor[c->touch[c->swing]] > c->contact_threshold_n) {
    event = swing_is_prosthetic(c) ? 1 : 0;
    reset_state(m, c, c->swing, time_s);
    if (c->has_knee) write_knee_gains(m, c);
    swing_state = 0;
    t = 0.0;
  }

  int prosthetic_swing = swing_is_prosthetic(c);
  double com_x = sensor[c->com_x];
  double balance = c->balance_cd * (com_x - sensor[c->ankle_x[c->stance]]) +
                   c->balance_cv * (sensor[c->com_vx] - c->speed_ref_m_s);
  double thigh_target, knee_target;
  if (swing_state == 0) {
    thigh_target = prosthetic_swing ? c->prosthetic_thigh_flex_rad : c->thigh_flex_rad;
    knee_target = c->knee_swing_flex_rad;
  } else if (swing_state == 1) {
    thigh_target = c->thigh_extend_rad;
    knee_target = c->knee_swing_extend_rad;
  } else {
    thigh_target = prosthetic_swing ? c->prosthetic_thigh_retract_rad : c->thigh_retract_rad;
    knee_target = c->knee_swing_retract_rad;
  }

  int sw_hip_q = c->hip_q[c->swing], sw_hip_v = c->hip_v[c->swing];
  int act_swing_hip = c->act_hip[c->swing];
  double swing_hip_setpoint = thigh_target + balance + pitch;
  double swing_hip_torque = c->hip_swing_kp * (swing_hip_setpoint - qpos[sw_hip_q]) +
                            (c->hip_swing_kd * (pitch_rate - qvel[sw_hip_v]));
  ctrl[act_swing_hip] = swing_hip_setpoint + c->swing_hip_kd_over_kp * pitch_rate;
  if (c->preswing) {
    if (swing_state != 0 || sensor[c->touch[c->swing]] < c->contact_threshold_n) {
      c->preswing = 0;
    } else if (fabs(swing_hip_torque) > c->preswing_limit_nm) {
      swing_hip_torque = copysign(c->preswing_limit_nm, swing_hip_torque);
      ctrl[act_swing_hip] =
          qpos[sw_hip_q] + (swing_hip_torque + c->hip_swing_kd * qvel[sw_hip_v]) / c->hip_swing_kp;
    }
  }
  int st_hip_q = c->hip_q[c->stance], st_hip_v = c->hip_v[c->stance];
  double stance_setpoint =
      qpos[st_hip_q] - pitch + c->torso_lean_rad - swing_hip_torque / c->torso_kp;
  ctrl[c->act_hip[c->stance]] =
      stance_setpoint + c->torso_kd_over_kp * (qvel[st_hip_v] - pitch_rate);

  if (c->stance == c->healthy) {
    if (t < c->load_s) {
      ctrl[c->act_healthy_knee] = c->knee_load_rad;
    } else {
      if (!c->loaded) {
        c->loaded = 1;
        set_gains(m, c->act_healthy_knee, c->knee_stance_kp, c->knee_stance_kd);
      }
      ctrl[c->act_healthy_knee] = c->knee_stance_rad;
    }
    ctrl[c->act_healthy_ankle] = t > c->pushoff_start_s ? c->ankle_pushoff_rad : c->ankle_stance_rad;
  } else if (t < c->pushoff_hold_s) {
    ctrl[c->act_healthy_knee] = c->knee_stance_rad;
    ctrl[c->act_healthy_ankle] = c->ankle_pushoff_rad;
  } else {
    ctrl[c->act_healthy_knee] = knee_target;
    ctrl[c->act_healthy_ankle] = c->ankle_swing_rad;
  }

  if (c->has_knee) {
    update_knee_phase(m, c, time_s, qpos, qvel, sensor);
    ctrl[c->act_prosthetic_knee] = c->setpoint_rad;
  }
  return event;
}

/* Walker._walk_one's loop. Returns 0, or -1 on a MuJoCo error (s->error holds its message),
 * or -2 if the samples would overflow s->capacity (the stride's deadline bounds its ticks). */
int ks_walk_stride(const mjModel* m, mjData* d, ks_step_fn step, ks_error_fn* user_error,
                   ks_controller* c, ks_stride* s) {
  s->n_ticks = 0;
  s->fell = 0;
  s->error[0] = '\0';
  if (setjmp(ks_jump)) {
    ks_leave(user_error);
    snprintf(s->error, sizeof s->error, "%s", ks_message);
    return -1;
  }
  ks_enter(user_error);
  int previous_stance = c->stance;
  double* out = s->samples;
  while (1) {
    for (int i = 0; i < s->nstep; i++) step(m, d);
    double time_s = d->time;
    if (s->n_ticks >= s->capacity) {
      ks_leave(user_error);
      return -2;
    }
    out[0] = d->qpos[s->sample_q[0]];
    out[1] = d->qpos[s->sample_q[1]];
    out[2] = d->qpos[s->sample_q[2]];
    out[3] = d->qpos[s->sample_q[3]];
    out[4] = d->sensordata[s->sample_touch[0]];
    out[5] = d->sensordata[s->sample_touch[1]];
    out[6] = d->geom_xpos[s->sample_z[0]];
    out[7] = d->geom_xpos[s->sample_z[1]];
    out += 8;
    s->n_ticks++;
    int event = update(m, d, c, time_s);
    if (event == 1) break;
    if (event == -1 || time_s > s->deadline || time_s < s->start_time) {
      s->fell = 1;
      break;
    }
    if (c->stance != previous_stance) {
      s->healthy_hs_knee = d->qpos[s->sample_q[1]];
      s->healthy_hs_s = time_s;
      previous_stance = c->stance;
    }
  }
  ks_leave(user_error);
  return 0;
}

/* The layout the Python side mirrors: sizes, then every field's offset in order. */
#define KS_OFFSET(type, field) ((long)offsetof(type, field))
long ks_layout(long* out, long n) {
  long layout[] = {
      (long)sizeof(ks_controller),
      (long)sizeof(ks_stride),
      KS_OFFSET(ks_controller, has_knee),
      KS_OFFSET(ks_controller, swing_flex_s),
      KS_OFFSET(ks_controller, healthy_swing_time_scale),
      KS_OFFSET(ks_controller, fall_z),
      KS_OFFSET(ks_controller, swe_onset_rate_rad_s),
      KS_OFFSET(ks_controller, knee_stiffness),
      KS_OFFSET(ks_controller, stance),
      KS_OFFSET(ks_controller, step_start_s),
      KS_OFFSET(ks_controller, setpoint_rad),
      KS_OFFSET(ks_stride, start_time),
      KS_OFFSET(ks_stride, samples),
      KS_OFFSET(ks_stride, n_ticks),
      KS_OFFSET(ks_stride, healthy_hs_knee),
      KS_OFFSET(ks_stride, error),
  };
  long count = (long)(sizeof layout / sizeof layout[0]);
  for (long i = 0; i < n && i < count; i++) out[i] = layout[i];
  return count;
}

/* The MuJoCo version of the headers this was compiled against (mjVERSION_HEADER). */
int ks_mujoco_version(void) { return mjVERSION_HEADER; }

/* SHA-256 of the Python reference (gait/controller.py, gait/walker.py) when this was built. */
#ifndef KS_REFERENCE_SHA256
#define KS_REFERENCE_SHA256 ""
#endif
const char* ks_reference_sha256(void) { return KS_REFERENCE_SHA256; }
