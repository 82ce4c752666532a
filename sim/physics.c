/*
 * physics.c - scripted truth of the simulated board (see physics.h).
 *
 * Every change appends a segment holding the complete state from its start time, so a query
 * at any earlier instant finds the state that was in force then. Motion inside a segment is a
 * constant body rate (possibly zero) that ends at t_end; a rotation towards a target snaps to
 * the exact target quaternion at t_end so rounding never accumulates.
 */
#include "physics.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG2RAD (M_PI / 180.0)
#define RAD2DEG (180.0 / M_PI)
#define NS_PER_S 1e9

typedef struct {
    uint64_t t0;
    quat_t q0;             /* orientation at t0 */
    double w_rad[3];       /* body rate while t < t_end */
    uint64_t t_end;        /* end of the motion (t_end <= t0: still) */
    bool snap;             /* at t_end the orientation is exactly q_target */
    quat_t q_target;
    double vib_hz;
    double vib_amp_mps2;
    int vib_axis;
    phys_frame_t vib_frame;
    uint64_t vib_t0;
    double lin_mps2[3];
    phys_frame_t lin_frame;
    double field_ned_ut[3];
    double temp_c;
} seg_t;

struct physics {
    seg_t *seg;
    size_t count;
    size_t cap;
};

/* ------------------------------------------------------------------ quaternion helpers */

static quat_t quat_mul(quat_t a, quat_t b)
{
    quat_t r;
    r.w = a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z;
    r.x = a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y;
    r.y = a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x;
    r.z = a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w;
    return r;
}

static quat_t quat_conj(quat_t q)
{
    quat_t r = { q.w, -q.x, -q.y, -q.z };
    return r;
}

static quat_t quat_normalize(quat_t q)
{
    double n = sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    if (n <= 0.0) {
        quat_t id = { 1.0, 0.0, 0.0, 0.0 };
        return id;
    }
    quat_t r = { q.w / n, q.x / n, q.y / n, q.z / n };
    return r;
}

/* exp of a rotation vector (rad): the quaternion of a rotation by |v| about v */
static quat_t quat_from_rotvec(const double v[3])
{
    double angle = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    quat_t r;
    if (angle < 1e-12) {
        r.w = 1.0;
        r.x = 0.5 * v[0];
        r.y = 0.5 * v[1];
        r.z = 0.5 * v[2];
        return quat_normalize(r);
    }
    double s = sin(0.5 * angle) / angle;
    r.w = cos(0.5 * angle);
    r.x = s * v[0];
    r.y = s * v[1];
    r.z = s * v[2];
    return r;
}

/* rotation vector (rad) of a unit quaternion, shortest way */
static void quat_to_rotvec(quat_t q, double v[3])
{
    if (q.w < 0.0) {
        q.w = -q.w;
        q.x = -q.x;
        q.y = -q.y;
        q.z = -q.z;
    }
    double s = sqrt(q.x * q.x + q.y * q.y + q.z * q.z);
    if (s < 1e-15) {
        v[0] = 2.0 * q.x;
        v[1] = 2.0 * q.y;
        v[2] = 2.0 * q.z;
        return;
    }
    double angle = 2.0 * atan2(s, q.w);
    v[0] = q.x / s * angle;
    v[1] = q.y / s * angle;
    v[2] = q.z / s * angle;
}

static void quat_to_matrix(quat_t q, double m[3][3])
{
    double ww = q.w * q.w, xx = q.x * q.x, yy = q.y * q.y, zz = q.z * q.z;
    m[0][0] = ww + xx - yy - zz;
    m[0][1] = 2.0 * (q.x * q.y - q.w * q.z);
    m[0][2] = 2.0 * (q.x * q.z + q.w * q.y);
    m[1][0] = 2.0 * (q.x * q.y + q.w * q.z);
    m[1][1] = ww - xx + yy - zz;
    m[1][2] = 2.0 * (q.y * q.z - q.w * q.x);
    m[2][0] = 2.0 * (q.x * q.z - q.w * q.y);
    m[2][1] = 2.0 * (q.y * q.z + q.w * q.x);
    m[2][2] = ww - xx - yy + zz;
}

void quat_rotate(quat_t q, const double v[3], double out[3])
{
    double m[3][3];
    quat_to_matrix(q, m);
    double r[3];
    for (int i = 0; i < 3; i++) {
        r[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
    }
    memcpy(out, r, sizeof(r));
}

void quat_rotate_inv(quat_t q, const double v[3], double out[3])
{
    double m[3][3];
    quat_to_matrix(q, m);
    double r[3];
    for (int i = 0; i < 3; i++) {
        r[i] = m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2];
    }
    memcpy(out, r, sizeof(r));
}

quat_t quat_from_euler_deg(double roll_deg, double pitch_deg, double yaw_deg)
{
    double hr = 0.5 * roll_deg * DEG2RAD;
    double hp = 0.5 * pitch_deg * DEG2RAD;
    double hy = 0.5 * yaw_deg * DEG2RAD;
    double cr = cos(hr), sr = sin(hr);
    double cp = cos(hp), sp = sin(hp);
    double cy = cos(hy), sy = sin(hy);
    /* q = q_z(yaw) * q_y(pitch) * q_x(roll) */
    quat_t q;
    q.w = cr * cp * cy + sr * sp * sy;
    q.x = sr * cp * cy - cr * sp * sy;
    q.y = cr * sp * cy + sr * cp * sy;
    q.z = cr * cp * sy - sr * sp * cy;
    return quat_normalize(q);
}

void quat_to_euler_deg(quat_t q, double *roll_deg, double *pitch_deg, double *yaw_deg)
{
    double m[3][3];
    quat_to_matrix(quat_normalize(q), m);
    double s = -m[2][0];
    if (s > 1.0) {
        s = 1.0;
    } else if (s < -1.0) {
        s = -1.0;
    }
    double roll = atan2(m[2][1], m[2][2]) * RAD2DEG;
    double pitch = asin(s) * RAD2DEG;
    double yaw = atan2(m[1][0], m[0][0]) * RAD2DEG;
    if (roll <= -180.0) {
        roll += 360.0;
    }
    if (yaw < 0.0) {
        yaw += 360.0;
    }
    if (yaw >= 360.0) {
        yaw -= 360.0;
    }
    *roll_deg = roll;
    *pitch_deg = pitch;
    *yaw_deg = yaw;
}

void physics_body_to_chip_imu(const double b[3], double chip[3])
{
    double r[3] = { b[0], -b[1], -b[2] };
    memcpy(chip, r, sizeof(r));
}

void physics_body_to_chip_mag(const double b[3], double chip[3])
{
    double r[3] = { -b[1], b[0], b[2] };
    memcpy(chip, r, sizeof(r));
}

/* ------------------------------------------------------------------ segments */

static const seg_t *seg_find(const physics_t *p, uint64_t t_ns)
{
    /* newest first: queries are almost always about the present */
    for (size_t i = p->count; i > 0; i--) {
        if (p->seg[i - 1].t0 <= t_ns) {
            return &p->seg[i - 1];
        }
    }
    return &p->seg[0];
}

static quat_t seg_orientation(const seg_t *s, uint64_t t_ns)
{
    if (t_ns <= s->t0 || s->t_end <= s->t0) {
        return s->q0;
    }
    if (t_ns >= s->t_end && s->snap) {
        return s->q_target;
    }
    uint64_t t = t_ns < s->t_end ? t_ns : s->t_end;
    double dt = (double)(t - s->t0) / NS_PER_S;
    double rv[3] = { s->w_rad[0] * dt, s->w_rad[1] * dt, s->w_rad[2] * dt };
    return quat_normalize(quat_mul(s->q0, quat_from_rotvec(rv)));
}

static bool seg_moving(const seg_t *s, uint64_t t_ns)
{
    return t_ns >= s->t0 && t_ns < s->t_end;
}

/* Start a new segment at t_ns that continues the current state (motion included). */
static seg_t *seg_begin(physics_t *p, uint64_t t_ns)
{
    seg_t *cur = &p->seg[p->count - 1];
    if (t_ns < cur->t0) {
        t_ns = cur->t0;
    }
    seg_t next = *cur;
    next.t0 = t_ns;
    next.q0 = seg_orientation(cur, t_ns);
    if (!seg_moving(cur, t_ns)) {
        next.t_end = t_ns;
        next.snap = false;
        memset(next.w_rad, 0, sizeof(next.w_rad));
    }
    if (t_ns == cur->t0) {
        *cur = next;
        return cur;
    }
    if (p->count == p->cap) {
        size_t cap = p->cap * 2;
        seg_t *grown = realloc(p->seg, cap * sizeof(*grown));
        if (grown == NULL) {
            *cur = next;  /* out of memory: lose history, keep the present right */
            return cur;
        }
        p->seg = grown;
        p->cap = cap;
    }
    p->seg[p->count] = next;
    p->count++;
    return &p->seg[p->count - 1];
}

static void seg_stop_motion(seg_t *s)
{
    s->t_end = s->t0;
    s->snap = false;
    memset(s->w_rad, 0, sizeof(s->w_rad));
}

static void field_ned(double ut, double dip_deg, double decl_deg, double out[3])
{
    double dip = dip_deg * DEG2RAD;
    double decl = decl_deg * DEG2RAD;
    out[0] = ut * cos(dip) * cos(decl);
    out[1] = ut * cos(dip) * sin(decl);
    out[2] = ut * sin(dip);
}

physics_t *physics_new(void)
{
    physics_t *p = calloc(1, sizeof(*p));
    if (p == NULL) {
        return NULL;
    }
    p->cap = 64;
    p->seg = calloc(p->cap, sizeof(*p->seg));
    if (p->seg == NULL) {
        free(p);
        return NULL;
    }
    p->count = 1;
    seg_t *s = &p->seg[0];
    s->q0.w = 1.0;
    s->q_target = s->q0;
    s->vib_frame = PHYS_FRAME_BODY;
    s->vib_axis = 2;
    s->lin_frame = PHYS_FRAME_NED;
    field_ned(48.0, 60.0, 0.0, s->field_ned_ut);
    s->temp_c = 25.0;
    return p;
}

void physics_free(physics_t *p)
{
    if (p != NULL) {
        free(p->seg);
        free(p);
    }
}

void physics_set_field(physics_t *p, uint64_t t_ns, double ut, double dip_deg, double decl_deg)
{
    seg_t *s = seg_begin(p, t_ns);
    field_ned(ut, dip_deg, decl_deg, s->field_ned_ut);
}

void physics_orient(physics_t *p, uint64_t t_ns, double roll_deg, double pitch_deg,
                    double yaw_deg)
{
    seg_t *s = seg_begin(p, t_ns);
    seg_stop_motion(s);
    s->q0 = quat_from_euler_deg(roll_deg, pitch_deg, yaw_deg);
}

void physics_rotate_to(physics_t *p, uint64_t t_ns, double dur_s, double roll_deg,
                       double pitch_deg, double yaw_deg)
{
    seg_t *s = seg_begin(p, t_ns);
    seg_stop_motion(s);
    quat_t target = quat_from_euler_deg(roll_deg, pitch_deg, yaw_deg);
    if (dur_s <= 0.0) {
        s->q0 = target;
        return;
    }
    /* body-frame relative rotation q0^-1 * q1; its axis is fixed in the body all the way */
    double rv[3];
    quat_to_rotvec(quat_mul(quat_conj(s->q0), target), rv);
    for (int i = 0; i < 3; i++) {
        s->w_rad[i] = rv[i] / dur_s;
    }
    s->t_end = s->t0 + (uint64_t)llround(dur_s * NS_PER_S);
    s->snap = true;
    s->q_target = target;
}

void physics_spin(physics_t *p, uint64_t t_ns, double dur_s, const double w_dps[3])
{
    seg_t *s = seg_begin(p, t_ns);
    seg_stop_motion(s);
    if (dur_s <= 0.0) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        s->w_rad[i] = w_dps[i] * DEG2RAD;
    }
    s->t_end = s->t0 + (uint64_t)llround(dur_s * NS_PER_S);
}

void physics_vibrate(physics_t *p, uint64_t t_ns, double hz, double amp_g, int axis,
                     phys_frame_t frame)
{
    seg_t *s = seg_begin(p, t_ns);
    if (hz <= 0.0 || amp_g == 0.0 || axis < 0 || axis > 2) {
        s->vib_hz = 0.0;
        s->vib_amp_mps2 = 0.0;
        return;
    }
    s->vib_hz = hz;
    s->vib_amp_mps2 = amp_g * PHYS_G0_MPS2;
    s->vib_axis = axis;
    s->vib_frame = frame;
    s->vib_t0 = s->t0;
}

void physics_linear_accel(physics_t *p, uint64_t t_ns, const double a_mps2[3],
                          phys_frame_t frame)
{
    seg_t *s = seg_begin(p, t_ns);
    memcpy(s->lin_mps2, a_mps2, sizeof(s->lin_mps2));
    s->lin_frame = frame;
}

uint64_t physics_motion_end_ns(const physics_t *p)
{
    const seg_t *s = &p->seg[p->count - 1];
    return s->t_end > s->t0 ? s->t_end : 0;
}

void physics_trim(physics_t *p, uint64_t t_ns)
{
    size_t drop = 0;
    while (drop + 1 < p->count && p->seg[drop + 1].t0 <= t_ns) {
        drop++;
    }
    if (drop > 0) {
        memmove(p->seg, p->seg + drop, (p->count - drop) * sizeof(*p->seg));
        p->count -= drop;
    }
}

void physics_truth(const physics_t *p, uint64_t t_ns, phys_truth_t *out)
{
    const seg_t *s = seg_find(p, t_ns);
    quat_t q = seg_orientation(s, t_ns);
    out->q = q;

    bool moving = seg_moving(s, t_ns);
    for (int i = 0; i < 3; i++) {
        out->gyro_dps[i] = moving ? s->w_rad[i] * RAD2DEG : 0.0;
    }

    /* linear acceleration of the board, NED */
    double a_ned[3] = { 0.0, 0.0, 0.0 };
    if (s->lin_frame == PHYS_FRAME_BODY) {
        quat_rotate(q, s->lin_mps2, a_ned);
    } else {
        memcpy(a_ned, s->lin_mps2, sizeof(a_ned));
    }
    if (s->vib_hz > 0.0 && t_ns >= s->vib_t0) {
        double ph = 2.0 * M_PI * s->vib_hz * ((double)(t_ns - s->vib_t0) / NS_PER_S);
        double v[3] = { 0.0, 0.0, 0.0 };
        v[s->vib_axis] = s->vib_amp_mps2 * sin(ph);
        double vn[3];
        if (s->vib_frame == PHYS_FRAME_BODY) {
            quat_rotate(q, v, vn);
        } else {
            memcpy(vn, v, sizeof(vn));
        }
        for (int i = 0; i < 3; i++) {
            a_ned[i] += vn[i];
        }
    }
    double f_ned[3] = { a_ned[0], a_ned[1], a_ned[2] - PHYS_G0_MPS2 };
    quat_rotate_inv(q, f_ned, out->accel_mps2);
    quat_rotate_inv(q, s->field_ned_ut, out->mag_ut);
    out->temp_c = s->temp_c;
}
