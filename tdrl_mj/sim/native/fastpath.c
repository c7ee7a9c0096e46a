/*
 * tdrl_mj compiled fast path: the primitives' closed-loop controllers and the per-primitive
 * ray sensing, in C over MuJoCo's own API.
 *
 * This file is a line-by-line port of tdrl_mj/sim/primitives.py (`_Run`, `_drive`,
 * `_stopped_short`, `_wall_ahead`, `_grab`, `_servo_phase`, `_servos_done`, `_holding_gold`)
 * and of `SubgoalSensor.observe` in tdrl_mj/sim/sensors.py. The Python code is the reference:
 * it makes the same mj_step calls in the same batches with the same ctrl writes and the same
 * floating-point comparisons, so the two paths end in bitwise-equal states (tests/
 * test_native.py checks it). Nothing here decides a physical outcome: MuJoCo does, and
 * Python reads the cell the base settled in.
 *
 * Built at first use by tdrl_mj/sim/native/__init__.py against the headers of the installed
 * mujoco wheel, with -ffp-contract=off so that no multiply-add is fused differently from
 * Python's arithmetic.
 */
#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <mujoco/mujoco.h>

/* ------------------------------------------------------------------ MuJoCo errors
 * The Python bindings turn an mju_error raised inside a binding call into an exception
 * with a thread-local handler of their own; here no binding call is active, so MuJoCo's
 * default would print and exit the process. Each entry point below therefore runs under
 * setjmp, and `on_error` (installed as mju_user_error, which MuJoCo consults only where no
 * thread-local handler is set) jumps back to it: the call returns -1 and Python raises
 * SimulationError with `tdrl_last_error()`. An error on a thread that is not inside one of
 * these calls goes to the handler that was there before, or to MuJoCo's default. */
typedef void (*error_handler)(const char*);
static error_handler previous_handler = 0;
static _Thread_local jmp_buf* error_jump = 0;
static _Thread_local char error_message[1024];

static void on_error(const char* message) {
  if (error_jump) {
    snprintf(error_message, sizeof error_message, "%s", message);
    longjmp(*error_jump, 1);
  }
  if (previous_handler) {
    previous_handler(message);
    return;
  }
  fprintf(stderr, "ERROR: %s\n\nPress Enter to exit ...", message);
  exit(EXIT_FAILURE);
}

static void install_error_handler(void) {
  if (mju_user_error != on_error) {
    previous_handler = mju_user_error;
    mju_user_error = on_error;
  }
}

/* The message of the last MuJoCo error caught on this thread. */
const char* tdrl_last_error(void) { return error_message; }

/* Must match `_Params` in __init__.py field for field. */
typedef struct {
  int batch;
  int elliptic;
  int base_q, base_v, base_u;
  int lift_q, lift_v, lift_u, lift_a;
  int finger_q[2], finger_v[2], finger_u[2], finger_a[2];
  int gold_q, gold_geom;
  int finger_geom[2];
  int wall_lo, wall_hi;
  double settle_pos_tol, settle_vel_tol, stall_speed, joint_settle_tol;
  double lift_down, finger_closed, grab_clearance, gold_half_size;
} tdrl_params;

/* Must match `_Sensor` in __init__.py. Arrays are owned by Python (numpy buffers). */
typedef struct {
  int site;          /* the sensor site */
  int n;             /* line-of-sight rays (subgoal instances) */
  int nring;         /* ring rays, cast after them */
  int nwalls;
  double min_ray;    /* shorter rays are never cast: visible at distance 0 */
  double tol;        /* graze tolerance, m */
  double ring_radius;
  const double* points;   /* (n, 2) instance points, m */
  const double* band;     /* (ngeom, 4) centre x, y and half size less the near band; */
  const int* is_wall;     /* (ngeom) 1 for a wall geom */
  const double* walls;    /* (nwalls, 4) lo x, lo y, hi x, hi y */
  const mjtByte* geomgroup;
  double* vec;            /* (n + nring, 3) ray buffer; the ring part is constant */
  double* dist;           /* (n + nring) */
  int* geomid;            /* (n + nring) */
} tdrl_sensor;

typedef struct {
  int remaining;
  int steps;
  double peak;
} run_t;

/* `_Run._max_normal_force` */
static double max_normal_force(const mjModel* m, const mjData* d, int elliptic) {
  if (elliptic) {
    int any = 0;
    double peak = 0.0;
    for (int i = 0; i < d->ncon; i++) {
      int adr = d->contact[i].efc_address;
      if (adr >= 0) {
        double f = d->efc_force[adr];
        if (!any || f > peak) peak = f;
        any = 1;
      }
    }
    return peak;
  }
  double peak = 0.0, wrench[6];
  for (int i = 0; i < d->ncon; i++) {
    mj_contactForce(m, d, i, wrench);
    if (wrench[0] > peak) peak = wrench[0];
  }
  return peak;
}

/* `_Run.step`: one batch; 0 (and no step) once the budget is spent. */
static int run_step(const mjModel* m, mjData* d, const tdrl_params* p, run_t* r) {
  int n = r->remaining > p->batch ? p->batch : r->remaining;
  if (n <= 0) return 0;
  for (int i = 0; i < n; i++) mj_step(m, d);
  r->steps += n;
  r->remaining -= n;
  if (d->ncon) {
    double force = max_normal_force(m, d, p->elliptic);
    if (force > r->peak) r->peak = force;
  }
  return 1;
}

static int on_wall(const tdrl_params* p, int g) {
  return g >= p->wall_lo && g < p->wall_hi;
}

/* `_wall_ahead` */
static int wall_ahead(const mjData* d, const tdrl_params* p, double tx, double ty) {
  for (int i = 0; i < d->ncon; i++) {
    const mjContact* c = d->contact + i;
    if (on_wall(p, c->geom[0]) || on_wall(p, c->geom[1])) {
      if (fabs(c->frame[0] * tx + c->frame[1] * ty) > 0.5) return 1;
    }
  }
  return 0;
}

/* `_stopped_short` */
static int stopped_short(const mjData* d, const tdrl_params* p, double tx, double ty,
                         double ex, double ey, double vx, double vy) {
  double remaining = ex * tx + ey * ty;
  double advancing = vx * tx + vy * ty;
  return remaining > p->settle_pos_tol && advancing < p->stall_speed && wall_ahead(d, p, tx, ty);
}

/* `_drive` without actuator noise; `travel` NULL for the drive back. */
static int drive(const mjModel* m, mjData* d, const tdrl_params* p, run_t* r,
                 double target_x, double target_y, const double* travel) {
  int q = p->base_q, v = p->base_v;
  double pos_tol = p->settle_pos_tol, vel_tol = p->settle_vel_tol;
  d->ctrl[p->base_u] = target_x;
  d->ctrl[p->base_u + 1] = target_y;
  for (;;) {
    if (!run_step(m, d, p, r)) return 0;
    double ex = target_x - d->qpos[q], ey = target_y - d->qpos[q + 1];
    double vx = d->qvel[v], vy = d->qvel[v + 1];
    if (fabs(ex) < pos_tol && fabs(ey) < pos_tol && fabs(vx) < vel_tol && fabs(vy) < vel_tol)
      return 1;
    if (travel && d->ncon && stopped_short(d, p, travel[0], travel[1], ex, ey, vx, vy))
      return 0;
  }
}

/* `_move`: drive to the neighbour; if stopped short, drive back. Python reads the cell.
 * Returns 1 if the drive there settled, 0 if not, -1 on a MuJoCo error. */
int tdrl_move(const mjModel* m, mjData* d, const tdrl_params* p, double here_x, double here_y,
              double there_x, double there_y, double travel_x, double travel_y, int budget,
              int* steps, double* peak) {
  jmp_buf jump;
  install_error_handler();
  if (setjmp(jump)) { error_jump = 0; return -1; }
  error_jump = &jump;
  run_t r = {budget, 0, 0.0};
  double travel[2] = {travel_x, travel_y};
  int arrived = drive(m, d, p, &r, there_x, there_y, travel);
  if (!arrived) drive(m, d, p, &r, here_x, here_y, 0);
  error_jump = 0;
  *steps = r.steps;
  *peak = r.peak;
  return arrived;
}

/* `_servos_done` */
static int servos_done(const mjData* d, const tdrl_params* p, int count, const int* q,
                       const int* v, const int* a, double target) {
  double tol = p->joint_settle_tol;
  for (int s = 0; s < count; s++) {
    if (fabs(d->qvel[v[s]]) > 10 * tol) return 0;
    int at_target = fabs(d->qpos[q[s]] - target) < tol;
    int ramped = fabs(d->act[a[s]] - target) < 1e-9;
    if (!(at_target || ramped)) return 0;
  }
  return 1;
}

/* `_servo_phase` */
static void servo_phase(const mjModel* m, mjData* d, const tdrl_params* p, run_t* r,
                        int count, const int* q, const int* v, const int* u, const int* a,
                        double target) {
  for (int s = 0; s < count; s++) d->ctrl[u[s]] = target;
  while (!servos_done(d, p, count, q, v, a, target) && run_step(m, d, p, r)) {
  }
}

/* `_holding_gold` */
static int holding_gold(const mjData* d, const tdrl_params* p) {
  if (d->qpos[p->gold_q + 2] - p->gold_half_size < p->grab_clearance || !d->ncon) return 0;
  int touch0 = 0, touch1 = 0;
  for (int i = 0; i < d->ncon; i++) {
    const int* g = d->contact[i].geom;
    int other;
    if (g[0] == p->gold_geom) other = g[1];
    else if (g[1] == p->gold_geom) other = g[0];
    else continue;
    if (other == p->finger_geom[0]) touch0 = 1;
    if (other == p->finger_geom[1]) touch1 = 1;
  }
  return touch0 && touch1;
}

/* `_grab`: lower, close, lift; on failure open again. Returns 1 if the gold is held, -1 on
 * a MuJoCo error. */
int tdrl_grab(const mjModel* m, mjData* d, const tdrl_params* p, int budget, int* steps,
              double* peak) {
  jmp_buf jump;
  install_error_handler();
  if (setjmp(jump)) { error_jump = 0; return -1; }
  error_jump = &jump;
  run_t r = {budget, 0, 0.0};
  const int lq[1] = {p->lift_q}, lv[1] = {p->lift_v}, lu[1] = {p->lift_u}, la[1] = {p->lift_a};
  servo_phase(m, d, p, &r, 1, lq, lv, lu, la, p->lift_down);
  servo_phase(m, d, p, &r, 2, p->finger_q, p->finger_v, p->finger_u, p->finger_a,
              p->finger_closed);
  servo_phase(m, d, p, &r, 1, lq, lv, lu, la, 0.0);
  int held = holding_gold(d, p);
  if (!held)
    servo_phase(m, d, p, &r, 2, p->finger_q, p->finger_v, p->finger_u, p->finger_a, 0.0);
  error_jump = 0;
  *steps = r.steps;
  *peak = r.peak;
  return held;
}

/* `_slab_1d`: 0 when the ray runs exactly along a face (numpy's 0/0). */
static int slab_1d(double lo, double hi, double delta, double* t_lo, double* t_hi) {
  double a, b;
  if (delta != 0.0) {
    a = lo / delta;
    b = hi / delta;
  } else if (lo == 0.0 || hi == 0.0) {
    return 0;
  } else {
    double sign = copysign(1.0, delta);
    a = copysign(INFINITY, lo) * sign;
    b = copysign(INFINITY, hi) * sign;
  }
  if (a <= b) { *t_lo = a; *t_hi = b; } else { *t_lo = b; *t_hi = a; }
  return 1;
}

/* `SubgoalSensor._clear_of_all_walls`: 1 clear, 0 blocked, 2 undecided (the reference).
 * Exported for tests/test_native.py. */
int clear_of_all_walls(const tdrl_sensor* s, double sx, double sy, double vx, double vy) {
  double length = hypot(vx, vy);
  for (int w = 0; w < s->nwalls; w++) {
    const double* box = s->walls + 4 * w;
    double x_in, x_out, y_in, y_out;
    if (!slab_1d(box[0] - sx, box[2] - sx, vx, &x_in, &x_out)) return 2;
    if (!slab_1d(box[1] - sy, box[3] - sy, vy, &y_in, &y_out)) return 2;
    double t_in = fmax(fmax(x_in, y_in), 0.0);
    double t_out = fmin(fmin(x_out, y_out), 1.0);
    if ((t_out - t_in) * length > s->tol) return 0;
  }
  return 1;
}

/* `_near_corner` */
static int near_corner(const tdrl_sensor* s, int geom, double ox, double oy, double vx,
                       double vy, double t) {
  if (geom < 0 || !s->is_wall[geom]) return 0;
  const double* b = s->band + 4 * geom;
  return fabs(ox + vx * t - b[0]) >= b[2] && fabs(oy + vy * t - b[1]) >= b[3];
}

/* `PhysicsWorld._sense` + `SubgoalSensor.observe`: mj_kinematics, one mj_multiRay for the
 * line of sight and the ring, then the graze rule. visible[i]: 1 visible, 0 blocked, 2 for
 * the reference to decide (a ray exactly along a face line), and the return value counts
 * those (-1: a MuJoCo error). ranges: ring readings from the ring sites (m, -1 for no hit). */
int tdrl_observe(const mjModel* m, mjData* d, const tdrl_sensor* s, unsigned char* visible,
                  double* ranges) {
  jmp_buf jump;
  install_error_handler();
  if (setjmp(jump)) { error_jump = 0; return -1; }
  error_jump = &jump;
  mj_kinematics(m, d);
  const double* origin = d->site_xpos + 3 * s->site;
  double ox = origin[0], oy = origin[1];
  for (int i = 0; i < s->n; i++) {
    double vx = s->points[2 * i] - ox, vy = s->points[2 * i + 1] - oy;
    visible[i] = hypot(vx, vy) <= s->min_ray ? 3 : 1;  /* 3: too short to cast */
    s->vec[3 * i] = visible[i] == 3 ? 1.0 : vx;
    s->vec[3 * i + 1] = vy;
    s->vec[3 * i + 2] = 0.0;
  }
  int total = s->n + s->nring;
  mj_multiRay(m, d, origin, s->vec, s->geomgroup, 1, -1, s->geomid, s->dist, 0, total,
              mjMAXVAL);
  for (int k = 0; k < s->nring; k++) {
    double dist = s->dist[s->n + k];
    ranges[k] = dist < 0.0 ? -1.0 : dist - s->ring_radius;
  }
  int undecided = 0;
  for (int i = 0; i < s->n; i++) {
    if (visible[i] == 3) { visible[i] = 1; continue; }
    double t = s->dist[i];
    if (!(t >= 0.0 && t < 1.0)) continue;
    double vx = s->points[2 * i] - ox, vy = s->points[2 * i + 1] - oy;
    visible[i] = near_corner(s, s->geomid[i], ox, oy, vx, vy, t)
                     ? (unsigned char)clear_of_all_walls(s, ox, oy, vx, vy)
                     : 0;
    undecided += visible[i] == 2;
  }
  error_jump = 0;
  return undecided;
}
