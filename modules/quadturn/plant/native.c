/* The plant's hot path in C: torques in, one DART step, every signal of Plant.outputs refreshed.
 *
 * A line-for-line translation of Plant.set_tau, Plant.step, Plant._refresh and Plant._contacts (plant.py, the
 * reference): same operations in the same order, so the outputs are bit-identical (tests/test_plant_native.py).
 * DART is reached through C++ member functions that dartpy exports, called with the Itanium C++ ABI (the object
 * pointer first; a returned Eigen vector through a hidden result pointer before it). The pointers to the world,
 * skeleton, DOFs, bodies and shape frames come from pybind11's cpp-conduit (native.py), and so do the byte
 * offsets of a Contact's members, which native.py checks against dartpy before it trusts this file.
 *
 * Built by quadturn.native with -ffp-contract=off: no fused multiply-add, so every product and sum rounds as in
 * Python. */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#define NDOF 18
#define NJ 12
#define NFEET 4
#define NCACHE 64
#define ACT_MAX_DELAY 50
#define NASPECT 8

/* Status codes, as quadturn.plant.PlantStatus. */
enum { OK = 0, FELL = 1, DIVERGED = 2 };

typedef struct {
    void (*world_step)(void *world, bool reset_command);
    void *(*skeleton_dof)(void *skeleton, size_t i);
    double (*dof_position)(const void *dof);
    double (*dof_velocity)(const void *dof);
    void (*dof_set_force)(void *dof, double force);
    const void *(*last_collision)(const void *world);
    size_t (*num_contacts)(const void *result);
    const void *(*contact)(const void *result, size_t i);
    const void *(*shape_frame)(const void *collision_object);
    void (*com)(double out[3], const void *body, const void *frame);
    void (*set_ext_force)(void *body, const double force[3], const double offset[3], bool force_local,
                          bool offset_local);
    void (*set_friction)(void *dynamics_aspect, const double *mu); /* DynamicsAspect::setFrictionCoeff */
    void (*com_velocity)(double out[3], const void *body, const void *relative_to, const void *in_coordinates_of);
    void (*angular_velocity)(double out[3], const void *frame, const void *relative_to,
                             const void *in_coordinates_of);
    void (*group_remove_frame)(void *group, const void *shape_frame);
    void (*group_add_frame)(void *group, const void *shape_frame);
    const double *(*world_transform)(const void *frame); /* Eigen::Isometry3d: 4 x 4, column-major */
    /* NSGS's renewal without new collision objects (renew): DART's detector's group and caches */
    void (*engine_remove)(void *dart_group, void *collision_object);
    void (*engine_add)(void *dart_group, void *collision_object);
    void (*forget_manifolds)(void *dart_detector, void *collision_object); /* notifyCollisionObjectDestroying */
    void *(*find_warm_start)(const void *constraint_solver);
    void (*clear_warm_start)(void *warm_start_cache);
} qt_dart_api;

/* The plant as C sees it; the Python Plant owns this struct (ctypes) and is the only writer outside a step. */
typedef struct {
    qt_dart_api api;
    void *world;
    void *dofs[NDOF];
    const void *feet[NFEET];
    void *trunk;
    const void *world_frame;
    const void *shape_frames[64]; /* collision shapes of the robot */
    int shape_codes[64];          /* 0..3 foot, 4 trunk */
    int n_shapes;
    size_t contact_normal, contact_force, contact_obj1, contact_obj2; /* byte offsets in a Contact (native.py) */
    long dof_of_joint[NJ];        /* quadturn joint order -> DART DOF index */
    double tau_max[NJ];
    double tau_min[NJ];
    double fall_height, fall_angle;
    int fall_on_trunk_contact;
    /* state (PlantState) */
    double forces[NDOF];
    double push_force[3];
    long push_steps;
    int diverged;
    /* collision-object -> code cache */
    const void *cache_obj[NCACHE];
    int cache_code[NCACHE];
    int n_cache;
    double *outputs; /* Plant.outputs: pos, rpy, rpy_rate, vel, omega, q, dq, f_n, f_t, contact, foot_pos, tau */
    /* actuator model (Plant._actuate), off unless act_on */
    int act_on;
    long act_delay, act_pos;           /* dead time (plant steps), the ring slot written next */
    double act_alpha;                  /* first-order lag factor per step (1: none) */
    double act_speed[NJ];              /* no-load speed of the torque-speed line (0: none) */
    double act_cmd[NJ], act_state[NJ]; /* the held, saturated command; the lag's output */
    double act_ring[(ACT_MAX_DELAY + 1) * NJ];
    /* foot slip (Plant._slip), and static/dynamic friction (Plant._apply_friction), off unless fric_on */
    int fric_on;
    double mu_static, mu_dynamic, stick_speed2; /* stick while the slip speed squared is below stick_speed2 */
    double fric_mu[NFEET];                      /* the coefficient of each foot's next step */
    double fric_applied[NFEET];                 /* the coefficient each foot's shapes hold */
    double slip[NFEET];                         /* tangential speed of the judged point after the last step */
    const void *foot_frames[NFEET];             /* the feet as dart::dynamics::Frame */
    size_t contact_point;
    /* NSGS contact solver (Plant._cold_start), off unless lcp_reset */
    int lcp_reset;
    void *lcp_group;                /* the constraint solver's collision group */
    const void *const *lcp_frames;  /* the shape frames renewed each step (the side with fewer) */
    long n_lcp_frames;
    double foot_radius;    /* a foot without contact is judged at its sphere's lowest point */
    /* the feet's points (Plant._feet_at): where foot_at_com, the body's centre of mass, else foot_point (body frame) */
    int foot_at_com[NFEET];
    double foot_point[3 * NFEET];
    double foot_com[3 * NFEET]; /* each foot body's centre of mass (world), refreshed before slip reads it */
    /* the cropped collision set (Plant._crop), off unless crop_on */
    int crop_on;
    double crop_center[2];          /* where the boxes were last chosen (NaN: choose at the next step) */
    double crop_half, crop_margin;  /* half side of the square of boxes; how far the trunk may move from the centre */
    void *crop_group;               /* the constraint solver's collision group */
    long n_boxes;
    const double *box_aabb;         /* xmin, ymin, xmax, ymax per box (terrain.BoxGrid.aabb) */
    const void **box_frames;        /* each box's shape frame (NULL until make_box made it) */
    double grid_x0, grid_y0, grid_cell;
    long grid_nx, grid_ny;
    const long *grid_start, *grid_items; /* cell ix ny + iy lists grid_items[grid_start[c] .. grid_start[c + 1]) */
    long *crop_active;              /* the boxes in the group, ascending */
    long n_active;
    long *crop_new;                 /* scratch: the boxes chosen */
    unsigned char *crop_mark;       /* scratch: 1 for a box already chosen (0 again after each choice) */
    const void *const *robot_frames; /* the robot's collision shape frames, in the group's order */
    long n_robot_frames;
    int crop_rev;      /* the renewed frames' ids in reverse order (NSGS's renewal reverses them each step): state */
    int crop_ids_rev;  /* the same, as the group holds them now (differs from crop_rev only after a restore) */
    int crop_force;    /* rebuild at the next step (after a restore) */
    const void *(*make_box)(long box); /* Terrain.node: makes box's shape frame, stores and returns it (NULL: failed) */
    int crop_lifo;     /* the detector orders pairs by ids reused last in, first out (DART's): rev reorders the robot */
    void *foot_aspects[NFEET * NASPECT]; /* each foot's shapes' DynamicsAspects (Plant._foot_dynamics) */
    int n_foot_aspects[NFEET];
    /* joint Coulomb friction as a torque (Plant._joint_friction, robot.joint_friction: torque), off unless jf_on */
    int jf_on;
    double jf_tau[NJ];  /* the file's Coulomb friction of each joint (N m), quadturn order */
    double jf_width;    /* the speed of the tanh's smoothing (rad/s) */
    double jf_forces[NDOF]; /* the forces DART gets: the held torques plus the friction */
    /* NSGS's renewal through the engine (Plant._cold_start, native.py's Renewal): DART's detector only */
    int lcp_fast;
    int lcp_stale;                  /* the renewed frames' collision objects are to be read again (after rebuild) */
    void *lcp_detector;             /* the DARTCollisionDetector */
    const void *lcp_solver;         /* the world's ConstraintSolver */
    void **lcp_objects;             /* the collision object of each of lcp_frames */
    size_t group_objects, info_object; /* byte offsets: the group's ObjectInfo vector, an ObjectInfo's object */
} qt_plant;

enum { O_POS = 0, O_RPY = 3, O_RATE = 6, O_VEL = 9, O_OMEGA = 12, O_Q = 15, O_DQ = 27, O_FN = 39, O_FT = 43,
       O_CONTACT = 47, O_FOOT = 51, O_TAU = 63, O_SLIP = 75, O_END = 79 };

/* Plant.set_tau: 0, or -(1 + i) for a non-finite torque of joint i (nothing changed). */
int qt_plant_set_tau(qt_plant *p, const double *tau)
{
    double s = 0.0;
    for (int i = 0; i < NJ; ++i) s += tau[i];
    if (!isfinite(s))
        for (int i = 0; i < NJ; ++i)
            if (!isfinite(tau[i])) return -(1 + i);
    if (p->act_on) {
        for (int i = 0; i < NJ; ++i) {
            double v = tau[i] < p->tau_max[i] ? tau[i] : p->tau_max[i];
            p->act_cmd[i] = v > p->tau_min[i] ? v : p->tau_min[i];
        }
        return 0;
    }
    double *view = p->outputs + O_TAU;
    for (int i = 0; i < NJ; ++i) {
        double v = tau[i] < p->tau_max[i] ? tau[i] : p->tau_max[i];
        view[i] = v > p->tau_min[i] ? v : p->tau_min[i];
        p->forces[p->dof_of_joint[i]] = view[i];
    }
    return 0;
}

/* Plant._actuate: the applied torques from the held command: dead time, lag, torque-speed line. */
static void actuate(qt_plant *p)
{
    const double *cmd = p->act_cmd;
    if (p->act_delay) {
        double *slot = p->act_ring + p->act_pos * NJ;
        for (int i = 0; i < NJ; ++i) slot[i] = p->act_cmd[i];
        p->act_pos = (p->act_pos + 1) % (p->act_delay + 1);
        cmd = p->act_ring + p->act_pos * NJ;
    }
    double *view = p->outputs + O_TAU;
    for (int i = 0; i < NJ; ++i) {
        double x = p->act_state[i], s = p->act_alpha < 1.0 ? x + p->act_alpha * (cmd[i] - x) : cmd[i];
        p->act_state[i] = s;
        double w0 = p->act_speed[i], w = p->outputs[O_DQ + i];
        if (w0 > 0.0 && s * w > 0.0) {
            double lim = p->tau_max[i] * (1.0 - fabs(w) / w0);
            if (lim < 0.0) lim = 0.0;
            if (s > lim) s = lim;
            else if (s < -lim) s = -lim;
        }
        view[i] = s;
        p->forces[p->dof_of_joint[i]] = s;
    }
}

static int code_of(qt_plant *p, const void *obj)
{
    for (int i = 0; i < p->n_cache; ++i)
        if (p->cache_obj[i] == obj) return p->cache_code[i];
    const void *frame = p->api.shape_frame(obj);
    int code = 5;
    for (int i = 0; i < p->n_shapes; ++i)
        if (p->shape_frames[i] == frame) code = p->shape_codes[i];
    if (p->n_cache < NCACHE) {
        p->cache_obj[p->n_cache] = obj;
        p->cache_code[p->n_cache++] = code;
    }
    return code;
}

/* Plant._contacts: accumulate the force on each foot and its normal part; returns whether the trunk touched. In
 * the same pass, each foot's first contact into first (NULL: none), which Plant._slip finds in a pass of its own. */
static bool contacts(qt_plant *p, double acc[16], const void *first[NFEET])
{
    bool trunk = false;
    for (int i = 0; i < 16; ++i) acc[i] = 0.0;
    for (int b = 0; b < NFEET; ++b) first[b] = NULL;
    const void *res = p->api.last_collision(p->world);
    size_t n = p->api.num_contacts(res);
    for (size_t i = 0; i < n; ++i) {
        const char *c = (const char *)p->api.contact(res, i);
        const double *nrm = (const double *)(c + p->contact_normal), *f = (const double *)(c + p->contact_force);
        int b = code_of(p, *(const void *const *)(c + p->contact_obj2));
        double sign = -1.0; /* the force acts on object 1's body */
        if (b == 5) {
            b = code_of(p, *(const void *const *)(c + p->contact_obj1));
            sign = 1.0;
        }
        if (b == 4) {
            trunk = true;
        } else if (b < 4) {
            if (first[b] == NULL) first[b] = c;
            double fx = f[0], fy = f[1], fz = f[2], *a = acc + 4 * b;
            a[0] += sign * fx;
            a[1] += sign * fy;
            a[2] += sign * fz;
            a[3] += fx * nrm[0] + fy * nrm[1] + fz * nrm[2];
        }
    }
    return trunk;
}

/* Plant._slip: per foot, the tangential speed of its first contact's point (first, from contacts; without one, of
 * its sphere's lowest point, normal +z); the output is 0 where contact is 0 and, with fric_on, the coefficient of its
 * next step (static below the stick speed, dynamic above it). Needs the outputs' foot_pos and foot_com. */
static void slip(qt_plant *p, const void *const first[NFEET])
{
    static const double up[3] = {0.0, 0.0, 1.0};
    for (int b = 0; b < NFEET; ++b) {
        const double *com = p->foot_com + 3 * b, *foot = p->outputs + O_FOOT + 3 * b;
        const double *pt, *nrm;
        double low[3];
        if (first[b] == NULL) {
            low[0] = foot[0];
            low[1] = foot[1];
            low[2] = foot[2] - p->foot_radius;
            pt = low;
            nrm = up;
        } else {
            pt = (const double *)((const char *)first[b] + p->contact_point);
            nrm = (const double *)((const char *)first[b] + p->contact_normal);
        }
        double v[3], w[3];
        p->api.com_velocity(v, p->feet[b], p->world_frame, p->world_frame);
        p->api.angular_velocity(w, p->foot_frames[b], p->world_frame, p->world_frame);
        double rx = pt[0] - com[0], ry = pt[1] - com[1], rz = pt[2] - com[2];
        double ux = v[0] + (w[1] * rz - w[2] * ry), uy = v[1] + (w[2] * rx - w[0] * rz),
               uz = v[2] + (w[0] * ry - w[1] * rx);
        double un = ux * nrm[0] + uy * nrm[1] + uz * nrm[2];
        double tx = ux - un * nrm[0], ty = uy - un * nrm[1], tz = uz - un * nrm[2];
        double s2 = tx * tx + ty * ty + tz * tz, speed = sqrt(s2);
        p->slip[b] = speed;
        p->outputs[O_SLIP + b] = p->outputs[O_CONTACT + b] > 0.0 ? speed : 0.0;
        if (p->fric_on) p->fric_mu[b] = s2 < p->stick_speed2 ? p->mu_static : p->mu_dynamic;
    }
}

/* Plant._apply_friction: give each foot's shapes the coefficient of its next step (when it changed), through their
   DynamicsAspects as the reference does (BodyNode::setFrictionCoeff sets the same aspects, but DART's next step
   then costs more). */
static void apply_friction(qt_plant *p)
{
    for (int b = 0; b < NFEET; ++b)
        if (p->fric_mu[b] != p->fric_applied[b]) {
            for (int j = 0; j < p->n_foot_aspects[b]; ++j)
                p->api.set_friction(p->foot_aspects[b * NASPECT + j], &p->fric_mu[b]);
            p->fric_applied[b] = p->fric_mu[b];
        }
}

/* sensors.rpy_from_rotvec */
static void rpy_from_rotvec(double rx, double ry, double rz, double out[3])
{
    double th2 = rx * rx + ry * ry + rz * rz;
    double r00, r10, r20, r21, r22;
    if (th2 < 1e-16) {
        r00 = 1.0; r10 = rz; r20 = -ry; r21 = rx; r22 = 1.0;
    } else {
        double th = sqrt(th2);
        double s = sin(th) / th, c = (1.0 - cos(th)) / th2;
        r00 = 1.0 - c * (ry * ry + rz * rz);
        r10 = c * rx * ry + s * rz;
        r20 = c * rx * rz - s * ry;
        r21 = c * ry * rz + s * rx;
        r22 = 1.0 - c * (rx * rx + ry * ry);
    }
    r20 = r20 < -1.0 ? -1.0 : (r20 > 1.0 ? 1.0 : r20);
    out[0] = atan2(r21, r22);
    out[1] = -asin(r20);
    out[2] = atan2(r10, r00);
}

/* sensors.rpy_rates */
static void rpy_rates(double pitch, double yaw, double wx, double wy, double wz, double out[3])
{
    double cy = cos(yaw), sy = sin(yaw), cp = cos(pitch);
    if (fabs(cp) < 1e-9) cp = copysign(1e-9, cp);
    double droll = (cy * wx + sy * wy) / cp;
    out[0] = droll;
    out[1] = -sy * wx + cy * wy;
    out[2] = wz + sin(pitch) * droll;
}

/* Plant._refresh: every output but tau from the skeleton's state and the last collision result. */
int qt_plant_refresh(qt_plant *p, int with_contacts)
{
    double pl[NDOF], vl[NDOF], sp = 0.0, sv = 0.0;
    for (int i = 0; i < NDOF; ++i) {
        pl[i] = p->api.dof_position(p->dofs[i]);
        sp += pl[i];
    }
    for (int i = 0; i < NDOF; ++i) {
        vl[i] = p->api.dof_velocity(p->dofs[i]);
        sv += vl[i];
    }
    double *o = p->outputs;
    if (!isfinite(sp + sv)) {
        p->diverged = 1;
        for (int i = 0; i < O_TAU; ++i) o[i] = NAN;
        for (int i = O_SLIP; i < O_END; ++i) o[i] = NAN;
        return DIVERGED;
    }
    double rpy[3], rate[3], acc[16];
    const void *first[NFEET];
    rpy_from_rotvec(pl[0], pl[1], pl[2], rpy);
    rpy_rates(rpy[1], rpy[2], vl[0], vl[1], vl[2], rate);
    bool trunk = with_contacts ? contacts(p, acc, first) : false;
    if (!with_contacts)
        for (int i = 0; i < 16; ++i) acc[i] = 0.0;
    for (int i = 0; i < 3; ++i) {
        o[O_POS + i] = pl[3 + i];
        o[O_RPY + i] = rpy[i];
        o[O_RATE + i] = rate[i];
        o[O_VEL + i] = vl[3 + i];
        o[O_OMEGA + i] = vl[i];
    }
    for (int i = 0; i < NJ; ++i) {
        o[O_Q + i] = pl[p->dof_of_joint[i]];
        o[O_DQ + i] = vl[p->dof_of_joint[i]];
    }
    for (int b = 0; b < NFEET; ++b) {
        double x = acc[4 * b], y = acc[4 * b + 1], z = acc[4 * b + 2], nf = acc[4 * b + 3];
        double t = x * x + y * y + z * z - nf * nf;
        o[O_FN + b] = nf;
        o[O_FT + b] = t > 0.0 ? sqrt(t) : 0.0;
        o[O_CONTACT + b] = nf > 0.0 ? 1.0 : 0.0;
        double *foot = o + O_FOOT + 3 * b, *com = p->foot_com + 3 * b;
        p->api.com(com, p->feet[b], p->world_frame);
        if (p->foot_at_com[b]) {
            for (int i = 0; i < 3; ++i) foot[i] = com[i];
        } else {
            const double *m = p->api.world_transform(p->foot_frames[b]), *f = p->foot_point + 3 * b;
            for (int i = 0; i < 3; ++i) foot[i] = m[i] * f[0] + m[4 + i] * f[1] + m[8 + i] * f[2] + m[12 + i];
        }
    }
    if (with_contacts) slip(p, first);
    if (pl[5] < p->fall_height || fabs(rpy[0]) > p->fall_angle || fabs(rpy[1]) > p->fall_angle
        || (trunk && p->fall_on_trunk_contact))
        return FELL;
    return OK;
}

static long cell_index(double v, double origin, double cell, long n)
{
    double f = floor((v - origin) / cell);
    if (f < 0.0) return 0;
    if (f > (double)(n - 1)) return n - 1;
    return (long)f;
}

/* terrain.BoxGrid.query: the boxes whose bounding box overlaps [x0, x1] x [y0, y1] into crop_new, ascending. */
static long query(qt_plant *p, double x0, double y0, double x1, double y1)
{
    long n = 0;
    long i0 = cell_index(x0, p->grid_x0, p->grid_cell, p->grid_nx), i1 = cell_index(x1, p->grid_x0, p->grid_cell, p->grid_nx);
    long j0 = cell_index(y0, p->grid_y0, p->grid_cell, p->grid_ny), j1 = cell_index(y1, p->grid_y0, p->grid_cell, p->grid_ny);
    for (long i = i0; i <= i1; ++i)
        for (long k = p->grid_start[i * p->grid_ny + j0]; k < p->grid_start[i * p->grid_ny + j1 + 1]; ++k) {
            long b = p->grid_items[k];
            const double *a = p->box_aabb + 4 * b;
            if (p->crop_mark[b] || !(a[0] <= x1 && a[2] >= x0 && a[1] <= y1 && a[3] >= y0)) continue;
            p->crop_mark[b] = 1;
            long at = n++; /* insertion: ascending */
            while (at > 0 && p->crop_new[at - 1] > b) {
                p->crop_new[at] = p->crop_new[at - 1];
                --at;
            }
            p->crop_new[at] = b;
        }
    for (long k = 0; k < n; ++k) p->crop_mark[p->crop_new[k]] = 0;
    return n;
}

/* Plant._rebuild: the robot's frames and the boxes leave in descending id order, the boxes crop_new[0..n) come
 * back by index (made on first use), then the robot's frames, their ids ascending (rev 0) or descending (1, with
 * crop_lifo only).
 * False when a box could not be made (nothing changed). */
static bool rebuild(qt_plant *p, long n, int rev)
{
    long nr = p->n_robot_frames;
    for (long k = 0; k < n; ++k)
        if (!p->box_frames[p->crop_new[k]] && !p->make_box(p->crop_new[k])) return false;
    for (long i = 0; i < nr; ++i)
        p->api.group_remove_frame(p->crop_group, p->robot_frames[p->crop_ids_rev ? i : nr - 1 - i]);
    for (long k = p->n_active - 1; k >= 0; --k)
        p->api.group_remove_frame(p->crop_group, p->box_frames[p->crop_active[k]]);
    for (long k = 0; k < n; ++k) p->api.group_add_frame(p->crop_group, p->box_frames[p->crop_new[k]]);
    for (long i = 0; i < nr; ++i)
        p->api.group_add_frame(p->crop_group, p->robot_frames[rev && p->crop_lifo ? nr - 1 - i : i]);
    for (long k = 0; k < n; ++k) p->crop_active[k] = p->crop_new[k];
    p->n_active = n;
    p->crop_rev = p->crop_ids_rev = rev;
    p->crop_force = 0;
    p->n_cache = 0; /* a new object may sit at a freed one's address */
    p->lcp_stale = 1;
    return true;
}

/* Plant._crop: choose the boxes again when the trunk left the margin or the state was restored; rebuild the group
 * when they changed or after a restore. Returns 1 when it did, 0 when not, -1 when a box could not be made. */
static int crop(qt_plant *p)
{
    double x = p->outputs[O_POS], y = p->outputs[O_POS + 1], m = p->crop_margin;
    if (fabs(x - p->crop_center[0]) <= m && fabs(y - p->crop_center[1]) <= m) return 0;
    p->crop_center[0] = x;
    p->crop_center[1] = y;
    double h = p->crop_half;
    long n = query(p, x - h, y - h, x + h, y + h);
    bool same = n == p->n_active;
    for (long k = 0; same && k < n; ++k) same = p->crop_new[k] == p->crop_active[k];
    if (same && !p->crop_force) return 0;
    return rebuild(p, n, p->crop_rev ^ p->lcp_reset) ? 1 : -1;
}

/* native.py's Renewal.refresh (its layout checks done there): each renewed frame's collision object, from the
 * group's ObjectInfo list. */
static void lcp_objects(qt_plant *p)
{
    const char *group = (const char *)p->lcp_group;
    const void *const *info = *(const void *const *const *)(group + p->group_objects);
    const void *const *end = *(const void *const *const *)(group + p->group_objects + sizeof(void *));
    for (; info < end; ++info) {
        const void *frame = *(const void *const *)*info;
        for (long i = 0; i < p->n_lcp_frames; ++i)
            if (p->lcp_frames[i] == frame) p->lcp_objects[i] = *(void *const *)((const char *)*info + p->info_object);
    }
    p->lcp_stale = 0;
}

/* Renewal.renew: DART's warm starts dropped as taking the frames out of the group and putting them back does (ids
 * back last in, first out; the objects' manifolds; the solver's ContactWarmStartCache), the objects kept. */
static void renew(qt_plant *p)
{
    if (p->lcp_stale) lcp_objects(p);
    for (long i = 0; i < p->n_lcp_frames; ++i) {
        p->api.engine_remove(p->lcp_group, p->lcp_objects[i]);
        p->api.forget_manifolds(p->lcp_detector, p->lcp_objects[i]);
    }
    for (long i = 0; i < p->n_lcp_frames; ++i) p->api.engine_add(p->lcp_group, p->lcp_objects[i]);
    void *cache = p->api.find_warm_start(p->lcp_solver);
    if (cache) p->api.clear_warm_start(cache);
}

/* Plant.step: one DART step with the held torques (and a pending push), then the refresh. */
int qt_plant_step(qt_plant *p)
{
    static const double zero[3] = {0.0, 0.0, 0.0};
    if (p->diverged) return DIVERGED;
    if (p->act_on) actuate(p);
    if (p->fric_on) apply_friction(p);
    const double *forces = p->forces;
    if (p->jf_on) { /* Plant._joint_friction: -tau_c tanh(dq / w_s) on each joint, added to the held torque */
        for (int i = 0; i < NDOF; ++i) p->jf_forces[i] = p->forces[i];
        for (int i = 0; i < NJ; ++i) {
            long d = p->dof_of_joint[i];
            p->jf_forces[d] = p->forces[d] - p->jf_tau[i] * tanh(p->outputs[O_DQ + i] / p->jf_width);
        }
        forces = p->jf_forces;
    }
    for (int i = 0; i < NDOF; ++i) p->api.dof_set_force(p->dofs[i], forces[i]);
    if (p->push_steps) {
        p->api.set_ext_force(p->trunk, p->push_force, zero, false, true);
        p->push_steps -= 1;
    }
    int renewed = p->crop_on ? crop(p) : 0;
    if (renewed < 0) { /* Terrain.node failed (out of memory): the step cannot keep the contacts */
        p->diverged = 1;
        return DIVERGED;
    }
    if (!renewed && p->lcp_reset) { /* Plant._cold_start: drop DART's warm starts on one side of every pair */
        if (p->lcp_fast) {
            renew(p);
        } else { /* new collision objects */
            for (long i = 0; i < p->n_lcp_frames; ++i) p->api.group_remove_frame(p->lcp_group, p->lcp_frames[i]);
            for (long i = 0; i < p->n_lcp_frames; ++i) p->api.group_add_frame(p->lcp_group, p->lcp_frames[i]);
            p->n_cache = 0; /* a new object may sit at a freed one's address */
        }
        p->crop_rev ^= 1; /* the frames' ids come back reversed (last in, first out: Plant._setup_crop) */
        p->crop_ids_rev ^= 1;
    }
    p->api.world_step(p->world, true);
    return qt_plant_refresh(p, 1);
}

/* Where each signal starts in Plant.outputs (and the end), so that plant.py can check them against SIGNALS. */
void qt_plant_layout(long out[14])
{
    static const long starts[14] = {O_POS, O_RPY, O_RATE, O_VEL, O_OMEGA, O_Q, O_DQ, O_FN, O_FT, O_CONTACT,
                                    O_FOOT, O_TAU, O_SLIP, O_END};
    for (int i = 0; i < 14; ++i) out[i] = starts[i];
}

/* The struct's size, so that native.py can check its ctypes mirror. */
size_t qt_plant_sizeof(void) { return sizeof(qt_plant); }
