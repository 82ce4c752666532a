/*
 * physics.c - scripted truth of the simulated board (see physics.h).
 *
 * Every change appends a segment holding the complete state from its start time, so a query
 * at any earlier instant finds the state that was in force then. Motion inside a segment is a
 * constant body rate (possibly zero) that ends at t_end; a rotation towards a target snaps to
 * the exact target quaternion at t_end so rounding never accumulates.
 *
 * A tumble is the one motion whose rate varies: its segment points to a track (below) that
 * gives rate and orientation as functions of a path parameter, integrated from the knot before
 * the query with the same substeps as the knots, so both are continuous and reproducible.
 */
#include "physics.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG2RAD (M_PI / 180.0)
#define RAD2DEG (180.0 / M_PI)
#define NS_PER_S 1e9

/* tumble tracks: the path parameter kept every 10 ms, integrated in 2.5 ms RK4 substeps */
#define TRACK_KNOT_NS 10000000u
#define TRACK_SUB_NS 2500000u

/*
 * A tumble follows the path E(tau) = aerospace Euler angles (roll, pitch, yaw) =
 * (c tau + ph_c, b tau + ph_b, a tau + ph_a) with incommensurate a, b, c: its body rate
 * w_E(tau) = (c - a sin(pitch), b cos(roll) + a sin(roll) cos(pitch),
 *             -b sin(roll) + a cos(roll) cos(pitch))
 * is a vector of products of sinusoids. The board moves along that path at a constant rate:
 * q(t) = q_off E(tau(t)) with d tau / dt = rate / |w_E(tau)|, so the body rate is
 * rate * w_E / |w_E| (constant magnitude, smoothly wandering direction; q_off = q0 E(0)^-1 puts
 * the start at the present orientation and does not change the body rate). Orientation is exact
 * for the integrated tau, so orientation and rate agree to the RK4 error of one scalar (~1e-12).
 * |w_E|^2 = a^2 + b^2 + c^2 - 2 a c sin(pitch) varies by less than 1.2x either way: tau moves
 * smoothly.
 */
typedef struct track {
    uint64_t t0;
    uint64_t t_end;
    double rate_rad;       /* |w|, rad/s */
    double a, b, c;        /* yaw, pitch, roll rates along the path, per unit of tau */
    double ph[3];          /* roll, pitch, yaw at tau = 0 (rad) */
    quat_t q_off;          /* q0 E(0)^-1 */
    size_t nknots;         /* knots computed so far (on demand, as time goes on) */
    size_t cap;
    double *knot;          /* tau(t0 + k TRACK_KNOT_NS) */
    struct track *next;
} track_t;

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
    track_t *track;        /* tumble: rate and orientation from the track (its knots grow) */
} seg_t;

struct physics {
    seg_t *seg;
    size_t count;
    size_t cap;
    track_t *tracks;       /* every tumble still referenced (or the newest) */
};

/* ------------------------------------------------------------------ quaternion helpers */

quat_t quat_mul(quat_t a, quat_t b)
{
    quat_t r;
    r.w = a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z;
    r.x = a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y;
    r.y = a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x;
    r.z = a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w;
    return r;
}

quat_t quat_conj(quat_t q)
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
void quat_to_rotvec(quat_t q, double v[3])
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

void physics_chip_imu_to_body(const double chip[3], double b[3])
{
    double r[3] = { chip[0], -chip[1], -chip[2] };
    memcpy(b, r, sizeof(r));
}

void physics_chip_mag_to_body(const double chip[3], double b[3])
{
    double r[3] = { chip[1], -chip[0], chip[2] };
    memcpy(b, r, sizeof(r));
}

/* ------------------------------------------------------------------ tumble tracks */

/* w_E(tau), the body rate of the Euler path per unit of tau */
static void track_path_rate(const track_t *tr, double tau, double w[3])
{
    const double roll = tr->c * tau + tr->ph[0];
    const double pitch = tr->b * tau + tr->ph[1];
    const double sr = sin(roll), cr = cos(roll), sp = sin(pitch), cp = cos(pitch);
    w[0] = tr->c - tr->a * sp;
    w[1] = tr->b * cr + tr->a * sr * cp;
    w[2] = -tr->b * sr + tr->a * cr * cp;
}

static double track_dtau(const track_t *tr, double tau)
{
    double w[3];
    track_path_rate(tr, tau, w);
    return tr->rate_rad / sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
}

/* tau after dt_ns from tau0 (RK4, substeps of TRACK_SUB_NS, the last one shorter) */
static double track_advance(const track_t *tr, double tau, uint64_t dt_ns)
{
    uint64_t done = 0;
    while (done < dt_ns) {
        uint64_t step = dt_ns - done < TRACK_SUB_NS ? dt_ns - done : TRACK_SUB_NS;
        const double h = (double)step / NS_PER_S;
        const double k1 = track_dtau(tr, tau);
        const double k2 = track_dtau(tr, tau + 0.5 * h * k1);
        const double k3 = track_dtau(tr, tau + 0.5 * h * k2);
        const double k4 = track_dtau(tr, tau + h * k3);
        tau += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        done += step;
    }
    return tau;
}

/* tau at t_ns (clamped to the track); knots are added up to the one before t_ns, so memory
 * follows the simulated time, not the requested duration */
static double track_tau(track_t *tr, uint64_t t_ns)
{
    if (t_ns <= tr->t0) {
        return tr->knot[0];
    }
    if (t_ns > tr->t_end) {
        t_ns = tr->t_end;
    }
    uint64_t rel = t_ns - tr->t0;
    size_t want = (size_t)(rel / TRACK_KNOT_NS);
    while (tr->nknots <= want) {
        if (tr->nknots == tr->cap) {
            size_t cap = tr->cap * 2;
            double *g = realloc(tr->knot, cap * sizeof(*g));
            if (g == NULL) {
                break;  /* out of memory: integrate from the last knot (slow, still right) */
            }
            tr->knot = g;
            tr->cap = cap;
        }
        tr->knot[tr->nknots] = track_advance(tr, tr->knot[tr->nknots - 1], TRACK_KNOT_NS);
        tr->nknots++;
    }
    size_t k = want < tr->nknots ? want : tr->nknots - 1;
    return track_advance(tr, tr->knot[k], rel - (uint64_t)k * TRACK_KNOT_NS);
}

static quat_t track_path(const track_t *tr, double tau)
{
    return quat_from_euler_deg((tr->c * tau + tr->ph[0]) * RAD2DEG,
                               (tr->b * tau + tr->ph[1]) * RAD2DEG,
                               (tr->a * tau + tr->ph[2]) * RAD2DEG);
}

static quat_t track_orientation(track_t *tr, uint64_t t_ns)
{
    return quat_normalize(quat_mul(tr->q_off, track_path(tr, track_tau(tr, t_ns))));
}

static void track_rate(track_t *tr, uint64_t t_ns, double w[3])
{
    track_path_rate(tr, track_tau(tr, t_ns), w);
    const double k = tr->rate_rad / sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    for (int i = 0; i < 3; i++) {
        w[i] *= k;
    }
}

/* splitmix64: the tumble's path parameters from its seed */
static double track_uniform(uint64_t *state, double lo, double hi)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return lo + (hi - lo) * ((double)(z >> 11) / 9007199254740992.0);
}

static track_t *track_new(uint64_t t0, uint64_t t_end, quat_t q0, double rate_dps, uint32_t seed)
{
    track_t *tr = calloc(1, sizeof(*tr));
    if (tr == NULL) {
        return NULL;
    }
    tr->t0 = t0;
    tr->t_end = t_end;
    tr->rate_rad = rate_dps * DEG2RAD;
    /* rates near (1, 2.31, 0.55): among the best found for covering every direction of a
     * fixed vector seen in the body (sim/SCENARIOS.md); each seed varies them by +-10 % and
     * draws the signs and the start phases */
    uint64_t st = 0x6D617267ull ^ ((uint64_t)seed << 32);  /* "marg" */
    tr->a = 1.0;
    tr->b = track_uniform(&st, 2.08, 2.54) * (track_uniform(&st, 0.0, 1.0) < 0.5 ? -1.0 : 1.0);
    tr->c = track_uniform(&st, 0.49, 0.60) * (track_uniform(&st, 0.0, 1.0) < 0.5 ? -1.0 : 1.0);
    for (int i = 0; i < 3; i++) {
        tr->ph[i] = track_uniform(&st, -M_PI, M_PI);
    }
    tr->q_off = quat_mul(q0, quat_conj(track_path(tr, 0.0)));
    tr->cap = 256;
    tr->knot = malloc(tr->cap * sizeof(*tr->knot));
    if (tr->knot == NULL) {
        free(tr);
        return NULL;
    }
    tr->knot[0] = 0.0;
    tr->nknots = 1;
    return tr;
}

static void track_free(track_t *tr)
{
    if (tr != NULL) {
        free(tr->knot);
        free(tr);
    }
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
    if (s->track != NULL) {
        return track_orientation(s->track, t_ns);  /* also after its end: held there */
    }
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
        next.track = NULL;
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
    s->track = NULL;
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
        while (p->tracks != NULL) {
            track_t *next = p->tracks->next;
            track_free(p->tracks);
            p->tracks = next;
        }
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

int physics_tumble(physics_t *p, uint64_t t_ns, double dur_s, double rate_dps, uint32_t seed)
{
    seg_t *s = seg_begin(p, t_ns);
    seg_stop_motion(s);
    if (dur_s <= 0.0 || rate_dps <= 0.0) {
        return 0;
    }
    uint64_t t_end = s->t0 + (uint64_t)llround(dur_s * NS_PER_S);
    track_t *tr = track_new(s->t0, t_end, s->q0, rate_dps, seed);
    if (tr == NULL) {
        return -1;  /* stays still */
    }
    tr->next = p->tracks;
    p->tracks = tr;
    s->track = tr;
    s->t_end = t_end;
    return 0;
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
    /* free the tracks no remaining segment refers to */
    track_t **link = &p->tracks;
    while (*link != NULL) {
        track_t *tr = *link;
        bool used = false;
        for (size_t i = 0; i < p->count && !used; i++) {
            used = p->seg[i].track == tr;
        }
        if (used) {
            link = &tr->next;
        } else {
            *link = tr->next;
            track_free(tr);
        }
    }
}

void physics_truth(const physics_t *p, uint64_t t_ns, phys_truth_t *out)
{
    const seg_t *s = seg_find(p, t_ns);
    quat_t q = seg_orientation(s, t_ns);
    out->q = q;

    bool moving = seg_moving(s, t_ns);
    double w[3] = { s->w_rad[0], s->w_rad[1], s->w_rad[2] };
    if (moving && s->track != NULL) {
        track_rate(s->track, t_ns, w);
    }
    for (int i = 0; i < 3; i++) {
        out->gyro_dps[i] = moving ? w[i] * RAD2DEG : 0.0;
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
