/* The wheel-terrain contact law of plant/contact.py, one physics step of the
 * wheels of 1 to MAX_AXLES axles (2 per axle, four for the two-axle robot), as a CPython extension: the same operations in the same order as the
 * Python reference (WheelTerrainContact._apply_python), so that both give the same
 * bits (tests/plant/test_plant_contact_native.py). Why C: the law in Python cost
 * about 25 us of a 100 us physics step (bench/RESULTS.md, "Plant: wheel-terrain contact").
 *
 * Compile with -ffp-contract=off (setup.py): a fused multiply-add would round
 * differently from Python.
 *
 * apply(states, params, hist, last) -> 9 n / 2 + n floats for n wheels
 *   states: getLinkStates(...) of the n wheels (computeLinkVelocity=1), axle by
 *           axle, left then right: items [0] centre, [1] orientation quaternion,
 *           [6] linear, [7] angular velocity
 *   params: array('d') in the order of enum param below
 *   hist:   array('d', 6 n), per wheel the shear state j_x, j_y and the backward-Euler
 *           history u, w_y, F_x, F_y, updated in place
 *   last:   array('d', 7 n), per wheel (W, z0, s, s_y, pull, F_y, T), written
 *   returns per axle (front first) force[3], centre[3], torque[3], then the n
 *   wheels' resisting torques T.
 *
 * joint_torques(...): the motor line, the resisting torques and the frame springs of
 * one physics step (plant/motor.py joint_torques, the reference), here so that the
 * plant's per-physics-step arithmetic runs in one call.
 *
 * steps(n, calls, body, client, sensed, controlled, mode, world, tau, k, c, line,
 *       contact, external): n physics steps of CfmmrPlant.step's loop (plant/cfmmr_plant.py
 *   _steps_python, the reference): per step getJointStates, the contact law and
 *   its forces (or the held external torques), joint_torques, TORQUE_CONTROL and
 *   stepSimulation, through the same pybullet functions with the same values, so
 *   the same bits; what it saves is the interpreter's work between those calls.
 *   calls:   (getJointStates, setJointMotorControlArray, stepSimulation,
 *             getLinkStates, applyExternalForce, applyExternalTorque)
 *   mode, world: pybullet.TORQUE_CONTROL, pybullet.WORLD_FRAME
 *   contact: None, or (wheel_links, axle_links, params, hist, last) of the law
 *   external: {link: (tx, ty, tz)} held torques in the world frame
 *
 * steps_capi(...): the same steps through PyBullet's C client API instead of its Python
 *   functions (Linux; bound by capi_bind, verified per body by capi_states, both
 *   from plant/pybullet_capi.py): the same commands with the same values. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <limits.h>
#include <math.h>
#include <string.h>

#define MAX_AXLES 8
#define MAX_WHEELS (2 * MAX_AXLES)

enum param {
    P_KIND,            /* 0: Bekker soil, 1: creep surface */
    P_R, P_V0, P_HKX, P_HKY, P_CN, P_WMAX,
    P_LOAD_GAIN, P_INV_EXPONENT, P_N1, P_RESISTANCE_GAIN, P_TAN_PHI, P_COHESION_WIDTH, P_INV_K,
    P_MU, P_CS, P_CRR, P_KN,
    P_H, P_SLIP_SINKAGE,   /* physics step [s]; slip-sinkage on (1) or off (0) */
    P_RHO,                 /* K / K_y: the lateral shear displacement's weight (1: isotropic) */
    P_COUNT
};

static int read_vec(PyObject *seq, double *out, Py_ssize_t n, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL)
        return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values", what, n);
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

/* One wheel's state: centre, quaternion, linear and angular velocity. */
typedef struct { double p[3], q[4], lin[3], ang[3]; } wheel_state;

/* The wheels' states into w; their number (2 per axle, at most MAX_WHEELS), or -1. */
static int read_states(PyObject *states, wheel_state w[MAX_WHEELS])
{
    PyObject *fast = PySequence_Fast(states, "states must be a sequence of link states");
    if (fast == NULL)
        return -1;
    int rc = -1;
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    if (n < 2 || n > MAX_WHEELS || n % 2 != 0) {
        PyErr_Format(PyExc_ValueError, "states must hold 2 link states per axle, 2 to %d, got %zd",
                     MAX_WHEELS, n);
        goto done;
    }
    for (int k = 0; k < n; k++) {
        PyObject *st = PySequence_Fast_GET_ITEM(fast, k);
        PyObject *parts = PySequence_Fast(st, "a link state must be a sequence");
        if (parts == NULL)
            goto done;
        int ok = PySequence_Fast_GET_SIZE(parts) >= 8
            && read_vec(PySequence_Fast_GET_ITEM(parts, 0), w[k].p, 3, "link position") == 0
            && read_vec(PySequence_Fast_GET_ITEM(parts, 1), w[k].q, 4, "link orientation") == 0
            && read_vec(PySequence_Fast_GET_ITEM(parts, 6), w[k].lin, 3, "link linear velocity") == 0
            && read_vec(PySequence_Fast_GET_ITEM(parts, 7), w[k].ang, 3, "link angular velocity") == 0;
        if (!ok && !PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "a link state needs velocities (computeLinkVelocity=1)");
        Py_DECREF(parts);
        if (!ok)
            goto done;
    }
    rc = (int)n;
done:
    Py_DECREF(fast);
    return rc;
}

static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t n, int writable, const char *what)
{
    if (PyObject_GetBuffer(obj, view, (writable ? PyBUF_WRITABLE : 0) | PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) < 0)
        return -1;
    if (view->itemsize != (Py_ssize_t)sizeof(double) || view->format == NULL
            || strcmp(view->format, "d") != 0 || view->len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s must be an array('d') of %zd values", what, n);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static void wheel_law(const double *P, const wheel_state *st, double *hist, double *last,
                      double *a, int k, double *torque)
{
    const double r = P[P_R], v0 = P[P_V0], hk_x = P[P_HKX], hk_y = P[P_HKY], h = P[P_H];
    const double c_n = P[P_CN], w_max = P[P_WMAX];
    const int soil = P[P_KIND] == 0.0;
    const double qx = st->q[0], qy = st->q[1], qz = st->q[2], qw = st->q[3];
    /* The wheel's spin axis (its body y axis) and the horizontal heading frame. */
    const double ax = 2.0 * (qx * qy - qz * qw), ay = 1.0 - 2.0 * (qx * qx + qz * qz);
    const double az = 2.0 * (qy * qz + qx * qw);
    const double norm = sqrt(ax * ax + ay * ay);
    const double yx = ax / norm, yy = ay / norm;
    const double *lin = st->lin, *ang = st->ang;
    double *hs = hist + 6 * k, *out = last + 7 * k;
    double z = r - st->p[2];               /* sinkage below the plane z = 0 */
    *torque = 0.0;
    if (z <= 0.0) {                        /* lift-off: the soil under the wheel relaxes */
        memset(hs, 0, 6 * sizeof(double));
        memset(out, 0, 7 * sizeof(double));
        return;
    }
    if (z > r)
        z = r;
    const double length = sqrt(2.0 * r * z - z * z);
    double jx = hs[0], jy = hs[1];
    /* Longitudinal slip of the shear state (steady state: j_x = s l / 2). */
    double S_eq = 2.0 * (jx > 0.0 ? jx : -jx) / length;
    if (S_eq > 1.0)
        S_eq = 1.0;
    double N, zs = z;
    if (soil) {
        /* Slip-sinkage (Lyasko): k_s = (1 + i) / (1 - i / 2). */
        if (P[P_SLIP_SINKAGE] != 0.0)
            zs = z * (1.0 - 0.5 * S_eq) / (1.0 + S_eq);
        N = pow(zs, P[P_INV_EXPONENT]) / P[P_LOAD_GAIN] - c_n * lin[2];
    } else {
        N = P[P_KN] * z - c_n * lin[2];
    }
    if (N <= 0.0) {
        memset(hs, 0, 6 * sizeof(double));
        memset(out, 0, 7 * sizeof(double));
        out[1] = z;
        return;
    }
    const double W = N < w_max ? N : w_max;
    const double vx = lin[0] * yy - lin[1] * yx;       /* heading x = (yy, -yx) */
    const double vy = lin[0] * yx + lin[1] * yy;
    const double rw = r * (ang[0] * ax + ang[1] * ay + ang[2] * az);
    const double u = rw - vx;
    const double wy = -vy;
    /* Transport speed of the soil through the patch: the faster of rim and ground. */
    double Vt = rw > 0.0 ? rw : -rw;
    const double avx = vx > 0.0 ? vx : -vx;
    if (avx > Vt)
        Vt = avx;
    const double hb = h * 2.0 * Vt / length;
    jx = (jx + h * u) / (1.0 + hb);
    jy = (jy + h * wy) / (1.0 + hb);
    /* The shear of the scaled displacement (j_x, rho j_y), along it (rho = 1, carpet's:
     * |j|, exactly). */
    const double rho = P[P_RHO];
    const double rjy = rho * jy;
    const double J = sqrt(jx * jx + rjy * rjy);
    double cap, resist, secant;
    if (soil) {
        const double inv_K = P[P_INV_K];
        cap = P[P_COHESION_WIDTH] * length + W * P[P_TAN_PHI];    /* H_max = c A + W tan phi */
        resist = P[P_RESISTANCE_GAIN] * pow(z, P[P_N1]);      /* the rut of the slip-sinkage */
        const double x = 2.0 * J * inv_K;
        if (x < 1e-6)
            secant = cap * inv_K;                                   /* dH/dj at j = 0 */
        else
            secant = cap * (1.0 - (1.0 - exp(-x)) / x) / J;
    } else {
        const double mu = P[P_MU], c_s = P[P_CS];
        cap = mu * W;
        resist = P[P_CRR] * W;
        const double y = 2.0 * c_s * J / (mu * length);
        secant = 2.0 * c_s * W / length * (y > 1e-6 ? tanh(y) / y : 1.0);
    }
    double den = 1.0 + hb + h * hk_x * secant;
    double fx = secant * (jx + h * (2.0 * u - hs[2] + hk_x * hs[4])) / den;
    const double lateral = secant * rho;
    den = 1.0 + hb + h * hk_y * lateral;
    double fy = lateral * (jy + h * (2.0 * wy - hs[3] + hk_y * hs[5])) / den;
    const double mag2 = fx * fx + fy * fy;
    if (mag2 > cap * cap) {
        const double scale = cap / sqrt(mag2);
        fx *= scale;
        fy *= scale;
    }
    hs[0] = jx; hs[1] = jy; hs[2] = u; hs[3] = wy; hs[4] = fx; hs[5] = fy;
    const double pull = fx - resist * vx / (avx > v0 ? avx : v0);
    const double T = r * fx;
    *torque = T;
    out[0] = W; out[1] = z; out[2] = 2.0 * jx / length; out[3] = 2.0 * jy / length;
    out[4] = pull; out[5] = fy; out[6] = T;
    /* World force at the wheel centre; roll torque of the lateral shear about the
     * centre (it acts at the contact, r below); -T about the spin axis. */
    const double fwx = pull * yy + fy * yx, fwy = -pull * yx + fy * yy;
    const double sign = (k & 1) == 0 ? 1.0 : -1.0;
    a[0] += fwx;
    a[1] += fwy;
    a[7] += N;
    a[2] += sign * fwx;
    a[3] += sign * fwy;
    a[8] += sign * N;
    const double rf = r * fy;
    a[4] += rf * yy - T * ax;
    a[5] += -rf * yx - T * ay;
    a[6] += -T * az;
}

/* The law for the n wheels in w (2 per axle): the history and the last values updated
 * in place, per axle (front first) force[3], centre[3], torque[3] into values, the
 * wheels' resisting torques into torques. */
static void law_forces(const double *P, const wheel_state *w, int n, double *hist, double *last,
                       double values[9 * MAX_AXLES], double torques[MAX_WHEELS])
{
    double acc[MAX_AXLES][9] = {{0.0}};
    for (int k = 0; k < n; k++)
        wheel_law(P, &w[k], hist, last, acc[k >> 1], k, &torques[k]);
    /* One force and one torque per axle: the wheel-centre forces moved to the axle
     * centre C; their lever arms +-(p_L - p_R) / 2 give the torque. */
    for (int axle = 0; axle < n / 2; axle++) {
        const double *pl = w[2 * axle].p, *pr = w[2 * axle + 1].p;
        const double *a = acc[axle];
        const double lx = 0.5 * (pl[0] - pr[0]), ly = 0.5 * (pl[1] - pr[1]), lz = 0.5 * (pl[2] - pr[2]);
        const double dfx = a[2], dfy = a[3], dfz = a[8];
        double *v = values + 9 * axle;
        v[0] = a[0];
        v[1] = a[1];
        v[2] = a[7];
        v[3] = 0.5 * (pl[0] + pr[0]);
        v[4] = 0.5 * (pl[1] + pr[1]);
        v[5] = 0.5 * (pl[2] + pr[2]);
        v[6] = a[4] + ly * dfz - lz * dfy;
        v[7] = a[5] + lz * dfx - lx * dfz;
        v[8] = a[6] + lx * dfy - ly * dfx;
    }
}

/* The law's params, hist and last buffers for n wheels; -1 with an exception set. */
static int law_buffers(PyObject *params_obj, PyObject *hist_obj, PyObject *last_obj, int n,
                       Py_buffer *pv, Py_buffer *hv, Py_buffer *lv)
{
    if (get_buffer(params_obj, pv, P_COUNT, 0, "params") < 0)
        return -1;
    if (get_buffer(hist_obj, hv, 6 * n, 1, "hist") < 0) {
        PyBuffer_Release(pv);
        return -1;
    }
    if (get_buffer(last_obj, lv, 7 * n, 1, "last") < 0) {
        PyBuffer_Release(pv);
        PyBuffer_Release(hv);
        return -1;
    }
    return 0;
}

static PyObject *contact_apply(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *states, *params_obj, *hist_obj, *last_obj;
    if (!PyArg_ParseTuple(args, "OOOO:apply", &states, &params_obj, &hist_obj, &last_obj))
        return NULL;
    wheel_state w[MAX_WHEELS];
    const int n = read_states(states, w);
    if (n < 0)
        return NULL;
    Py_buffer pv, hv, lv;
    if (law_buffers(params_obj, hist_obj, last_obj, n, &pv, &hv, &lv) < 0)
        return NULL;
    double values[9 * MAX_AXLES], torques[MAX_WHEELS];
    law_forces(pv.buf, w, n, hv.buf, lv.buf, values, torques);
    PyBuffer_Release(&pv);
    PyBuffer_Release(&hv);
    PyBuffer_Release(&lv);
    PyObject *ret = PyTuple_New(9 * (n / 2) + n);
    if (ret == NULL)
        return NULL;
    Py_ssize_t slot = 0;
    for (int i = 0; i < 9 * (n / 2); i++)
        PyTuple_SET_ITEM(ret, slot++, PyFloat_FromDouble(values[i]));
    for (int k = 0; k < n; k++)
        PyTuple_SET_ITEM(ret, slot++, PyFloat_FromDouble(torques[k]));
    return ret;
}

/* Item i of a sequence as a double; -1 with an exception set on failure. */
static int item_double(PyObject *fast, Py_ssize_t i, double *out)
{
    *out = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* Item j of joint state s: (q, qdot, ...). */
static int state_item(PyObject *states_fast, Py_ssize_t s, Py_ssize_t j, double *out)
{
    PyObject *st = PySequence_Fast(PySequence_Fast_GET_ITEM(states_fast, s), "a joint state must be a sequence");
    if (st == NULL)
        return -1;
    int rc = -1;
    if (PySequence_Fast_GET_SIZE(st) <= j)
        PyErr_SetString(PyExc_ValueError, "a joint state needs its position and velocity");
    else
        rc = item_double(st, j, out);
    Py_DECREF(st);
    return rc;
}

static int read_line(PyObject *line, double *stall, double *slope, double *limit);

/* The torque command t at wheel rate omega through the motor's torque-speed line
 * (stall torque, slope) and its current limit (plant/motor.py). */
static double motor_line(double t, double omega, double stall, double slope, double limit)
{
    double high = stall - slope * omega;
    double low = -stall - slope * omega;
    if (high > limit)
        high = limit;
    if (low < -limit)
        low = -limit;
    return t > high ? high : t < low ? low : t;
}

/* joint_torques(states, commands, resisting, stiffness, damping, line) -> list: the
 * reference plant/motor.py joint_torques in C, the same operations in the same order. */
static PyObject *joint_torques(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *states, *commands, *resisting, *stiffness, *damping, *line;
    if (!PyArg_ParseTuple(args, "OOOOOO:joint_torques", &states, &commands, &resisting, &stiffness,
                          &damping, &line))
        return NULL;
    PyObject *sf = NULL, *cf = NULL, *rf = NULL, *kf = NULL, *df = NULL, *out = NULL;
    sf = PySequence_Fast(states, "states must be a sequence");
    cf = PySequence_Fast(commands, "commands must be a sequence");
    kf = PySequence_Fast(stiffness, "stiffness must be a sequence");
    df = PySequence_Fast(damping, "damping must be a sequence");
    if (sf == NULL || cf == NULL || kf == NULL || df == NULL)
        goto done;
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(cf), m = PySequence_Fast_GET_SIZE(kf);
    const Py_ssize_t ns = PySequence_Fast_GET_SIZE(sf);
    const int motor = line != Py_None;
    if (PySequence_Fast_GET_SIZE(df) != m || ns < m || (motor && ns < n + m)) {
        PyErr_SetString(PyExc_ValueError, "joint_torques: states, commands, stiffness and damping disagree");
        goto done;
    }
    double stall = 0.0, slope = 0.0, limit = 0.0;
    if (motor && read_line(line, &stall, &slope, &limit) < 0)
        goto done;
    if (resisting != Py_None) {
        rf = PySequence_Fast(resisting, "resisting must be a sequence");
        if (rf == NULL)
            goto done;
        if (PySequence_Fast_GET_SIZE(rf) < n) {
            PyErr_SetString(PyExc_ValueError, "resisting must hold one torque per command");
            goto done;
        }
    }
    out = PyList_New(n + m);
    if (out == NULL)
        goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        double t;
        if (item_double(cf, i, &t) < 0)
            goto fail;
        if (motor) {
            double omega;
            if (state_item(sf, i, 1, &omega) < 0)
                goto fail;
            t = motor_line(t, omega, stall, slope, limit);
        }
        if (rf != NULL) {
            double tr;
            if (item_double(rf, i, &tr) < 0)
                goto fail;
            t = t - tr;
        }
        PyList_SET_ITEM(out, i, PyFloat_FromDouble(t));
    }
    for (Py_ssize_t j = 0; j < m; j++) {
        double k, c, q, qd;
        if (item_double(kf, j, &k) < 0 || item_double(df, j, &c) < 0
                || state_item(sf, ns - m + j, 0, &q) < 0 || state_item(sf, ns - m + j, 1, &qd) < 0)
            goto fail;
        PyList_SET_ITEM(out, n + j, PyFloat_FromDouble(-k * q - c * qd));
    }
    goto done;
fail:
    Py_CLEAR(out);
done:
    Py_XDECREF(sf);
    Py_XDECREF(cf);
    Py_XDECREF(rf);
    Py_XDECREF(kf);
    Py_XDECREF(df);
    return out;
}

/* f(*args) with args borrowed; a new reference or NULL. */
static PyObject *call(PyObject *f, PyObject *const *args, size_t n)
{
    return PyObject_Vectorcall(f, args, n, NULL);
}

/* A tuple of n doubles; NULL with an exception set. */
static PyObject *doubles(const double *v, int n)
{
    PyObject *t = PyTuple_New(n);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < n; i++) {
        PyObject *x = PyFloat_FromDouble(v[i]);
        if (x == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, x);
    }
    return t;
}

/* The contact law's forces of one physics step (WheelTerrainContact.apply): a new
 * reference to the wheels' resisting torques, or NULL. */
static PyObject *apply_contact(PyObject *const *fn, PyObject *body, PyObject *client, PyObject *world,
                               PyObject *contact, PyObject *external)
{
    PyObject *wheel_links = PyTuple_GET_ITEM(contact, 0), *axle_links = PyTuple_GET_ITEM(contact, 1);
    PyObject *one = PyLong_FromLong(1);
    if (one == NULL)
        return NULL;
    PyObject *ls_args[5] = {body, wheel_links, one, one, client};
    PyObject *states = call(fn[3], ls_args, 5);
    Py_DECREF(one);
    if (states == NULL)
        return NULL;
    PyObject *law_args = PyTuple_Pack(4, states, PyTuple_GET_ITEM(contact, 2), PyTuple_GET_ITEM(contact, 3),
                                      PyTuple_GET_ITEM(contact, 4));
    Py_DECREF(states);
    if (law_args == NULL)
        return NULL;
    PyObject *out = contact_apply(NULL, law_args);
    Py_DECREF(law_args);
    if (out == NULL)
        return NULL;
    const Py_ssize_t n_axles = PySequence_Size(axle_links);
    if (n_axles < 0 || PyTuple_GET_SIZE(out) < 9 * n_axles) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "steps: the contact law's axles and axle_links disagree");
        Py_DECREF(out);
        return NULL;
    }
    for (Py_ssize_t a = 0; a < n_axles; a++) {
        PyObject *link = PySequence_GetItem(axle_links, a);
        if (link == NULL)
            goto fail;
        const Py_ssize_t i = 9 * a;
        double v[9];
        for (int j = 0; j < 9; j++)
            v[j] = PyFloat_AS_DOUBLE(PyTuple_GET_ITEM(out, i + j));
        if (PyDict_GET_SIZE(external)) {
            PyObject *extra = PyDict_GetItemWithError(external, link);
            if (extra == NULL && PyErr_Occurred()) {
                Py_DECREF(link);
                goto fail;
            }
            if (extra != NULL) {
                double e[3];
                for (int j = 0; j < 3; j++) {
                    PyObject *item = PySequence_GetItem(extra, j);
                    e[j] = item ? PyFloat_AsDouble(item) : -1.0;
                    Py_XDECREF(item);
                    if (e[j] == -1.0 && PyErr_Occurred()) {
                        Py_DECREF(link);
                        goto fail;
                    }
                }
                v[6] = v[6] + e[0];
                v[7] = v[7] + e[1];
                v[8] = v[8] + e[2];
            }
        }
        PyObject *force = doubles(v, 3), *centre = doubles(v + 3, 3), *torque = doubles(v + 6, 3);
        PyObject *r1 = NULL, *r2 = NULL;
        if (force != NULL && centre != NULL && torque != NULL) {
            PyObject *fa[6] = {body, link, force, centre, world, client};
            r1 = call(fn[4], fa, 6);
            if (r1 != NULL) {
                PyObject *ta[5] = {body, link, torque, world, client};
                r2 = call(fn[5], ta, 5);
            }
        }
        Py_XDECREF(force);
        Py_XDECREF(centre);
        Py_XDECREF(torque);
        Py_XDECREF(r1);
        Py_DECREF(link);
        if (r2 == NULL)
            goto fail;
        Py_DECREF(r2);
    }
    PyObject *resisting = PyTuple_GetSlice(out, 9 * n_axles, PyTuple_GET_SIZE(out));
    Py_DECREF(out);
    return resisting;
fail:
    Py_DECREF(out);
    return NULL;
}

static PyObject *steps(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t n;
    PyObject *calls, *body, *client, *sensed, *controlled, *mode, *world, *tau, *k, *c, *line, *contact, *external;
    if (!PyArg_ParseTuple(args, "nO!OOOOOOOOOOOO!:steps", &n, &PyTuple_Type, &calls, &body, &client, &sensed,
                          &controlled, &mode, &world, &tau, &k, &c, &line, &contact, &PyDict_Type, &external))
        return NULL;
    if (PyTuple_GET_SIZE(calls) != 6) {
        PyErr_SetString(PyExc_ValueError, "steps: calls must hold the six pybullet functions");
        return NULL;
    }
    if (contact != Py_None && (!PyTuple_Check(contact) || PyTuple_GET_SIZE(contact) != 5)) {
        PyErr_SetString(PyExc_ValueError, "steps: contact must be None or a 5-tuple");
        return NULL;
    }
    const Py_ssize_t n_sensed = PySequence_Size(sensed);
    if (n_sensed < 0)
        return NULL;
    PyObject *const *fn = &PyTuple_GET_ITEM(calls, 0);
    PyObject *empty = PyTuple_New(0);
    PyObject *kwnames = Py_BuildValue("(ss)", "forces", "physicsClientId");
    PyObject *held = PyDict_Items(external);
    PyObject *result = NULL;
    if (empty == NULL || kwnames == NULL || held == NULL)
        goto done;
    for (Py_ssize_t step = 0; step < n; step++) {
        PyObject *states = NULL, *resisting = NULL;
        if (n_sensed) {
            PyObject *ja[3] = {body, sensed, client};
            states = call(fn[0], ja, 3);
        } else {
            states = empty;
            Py_INCREF(states);
        }
        if (states == NULL)
            goto done;
        if (contact != Py_None) {
            resisting = apply_contact(fn, body, client, world, contact, external);
            if (resisting == NULL) {
                Py_DECREF(states);
                goto done;
            }
        } else {
            resisting = Py_None;
            Py_INCREF(resisting);
            for (Py_ssize_t i = 0; i < PyList_GET_SIZE(held); i++) {
                PyObject *pair = PyList_GET_ITEM(held, i);
                PyObject *ta[5] = {body, PyTuple_GET_ITEM(pair, 0), PyTuple_GET_ITEM(pair, 1), world, client};
                PyObject *r = call(fn[5], ta, 5);
                if (r == NULL) {
                    Py_DECREF(states);
                    Py_DECREF(resisting);
                    goto done;
                }
                Py_DECREF(r);
            }
        }
        PyObject *jt_args = PyTuple_Pack(6, states, tau, resisting, k, c, line);
        Py_DECREF(states);
        Py_DECREF(resisting);
        if (jt_args == NULL)
            goto done;
        PyObject *forces = joint_torques(NULL, jt_args);
        Py_DECREF(jt_args);
        if (forces == NULL)
            goto done;
        PyObject *ma[5] = {body, controlled, mode, forces, client};
        PyObject *r = PyObject_Vectorcall(fn[1], ma, 3, kwnames);
        Py_DECREF(forces);
        if (r == NULL)
            goto done;
        Py_DECREF(r);
        PyObject *sa[1] = {client};
        r = call(fn[2], sa, 1);
        if (r == NULL)
            goto done;
        Py_DECREF(r);
    }
    result = Py_None;
    Py_INCREF(result);
done:
    Py_XDECREF(empty);
    Py_XDECREF(kwnames);
    Py_XDECREF(held);
    return result;
}

/* ------------------------------------------------------------------------------
 * The physics steps through PyBullet's C client API (Bullet's PhysicsClientC_API.h):
 * the same commands pybullet's Python functions submit, with the same values, minus
 * the Python objects built and parsed at every call (bench/bench_plant.py --loops).
 * The functions are resolved from pybullet's own extension module (dlopen with
 * RTLD_NOLOAD: the copy Python has loaded); the client handle of a Python physics
 * client id comes from pybullet's getPhysicsClient, whose address plant/pybullet_capi.py
 * finds. One command per force and per torque, as pybullet submits them:
 * b3ApplyExternalForce stores the i-th vector at index i, not 3 i, so a command
 * holding two of them would overlap their components. */
#ifndef _WIN32
#include <dlfcn.h>
#include <stdint.h>

typedef void *b3handle;
/* struct b3LinkState of Bullet's SharedMemoryPublic.h. */
typedef struct {
    double world_position[3], world_orientation[4], local_inertial_position[3], local_inertial_orientation[4],
        link_frame_position[3], link_frame_orientation[4], linear_velocity[3], angular_velocity[3],
        aabb_min[3], aabb_max[3];
} b3_link_state;

static struct {
    b3handle (*client)(int);
    b3handle (*request_state)(b3handle, int);
    int (*request_link_velocity)(b3handle, int);
    int (*request_forward_kinematics)(b3handle, int);
    b3handle (*submit)(b3handle, b3handle);
    int (*status_type)(b3handle);
    int (*actual_state)(b3handle, int *, int *, int *, const double **, const double **, const double **,
                        const double **);
    int (*link_state)(b3handle, b3handle, int, b3_link_state *);
    b3handle (*control)(b3handle, int, int);
    int (*control_force)(b3handle, int, double);
    b3handle (*force_command)(b3handle);
    void (*force)(b3handle, int, int, const double *, const double *, int);
    void (*torque)(b3handle, int, int, const double *, int);
    b3handle (*step)(b3handle);
    int bound;
} b3;

/* capi_bind(path, get_physics_client_address): resolve the b3 functions from the loaded
 * pybullet extension at path; get_physics_client_address is pybullet's
 * getPhysicsClient(int) in this process. */
static PyObject *capi_bind(PyObject *self, PyObject *args)
{
    (void)self;
    const char *path;
    unsigned long long address;
    if (!PyArg_ParseTuple(args, "sK:capi_bind", &path, &address))
        return NULL;
    void *lib = dlopen(path, RTLD_NOW | RTLD_NOLOAD);
    if (lib == NULL) {
        PyErr_Format(PyExc_OSError, "capi_bind: %s is not loaded: %s", path, dlerror());
        return NULL;
    }
    static const char *const names[] = {
        "b3RequestActualStateCommandInit", "b3RequestActualStateCommandComputeLinkVelocity",
        "b3RequestActualStateCommandComputeForwardKinematics", "b3SubmitClientCommandAndWaitStatus",
        "b3GetStatusType", "b3GetStatusActualState", "b3GetLinkState", "b3JointControlCommandInit2",
        "b3JointControlSetDesiredForceTorque", "b3ApplyExternalForceCommandInit", "b3ApplyExternalForce",
        "b3ApplyExternalTorque", "b3InitStepSimulationCommand",
    };
    /* The function-pointer members in the order of names (object pointers to them). */
    void *const slots[] = {
        &b3.request_state, &b3.request_link_velocity, &b3.request_forward_kinematics, &b3.submit,
        &b3.status_type, &b3.actual_state, &b3.link_state, &b3.control, &b3.control_force,
        &b3.force_command, &b3.force, &b3.torque, &b3.step,
    };
    void *found[sizeof names / sizeof names[0]];
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        found[i] = dlsym(lib, names[i]);
        if (found[i] == NULL) {
            PyErr_Format(PyExc_OSError, "capi_bind: %s does not export %s", path, names[i]);
            dlclose(lib);
            return NULL;
        }
    }
    /* Closing drops only this reference: Python keeps its extension modules loaded. */
    dlclose(lib);
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        memcpy(slots[i], &found[i], sizeof(void *));
    const uintptr_t fn = (uintptr_t)address;
    memcpy(&b3.client, &fn, sizeof(void *));
    b3.bound = 1;
    Py_RETURN_NONE;
}

/* The C client of physics client id `client`, or NULL with an exception set. */
static b3handle capi_client(int client)
{
    if (!b3.bound) {
        PyErr_SetString(PyExc_RuntimeError, "the PyBullet C API is not bound (capi_bind)");
        return NULL;
    }
    b3handle sm = b3.client(client);
    if (sm == NULL)
        PyErr_Format(PyExc_RuntimeError, "physics client %d: not connected to physics server", client);
    return sm;
}

/* The items of a sequence (at most max) into ints, or into doubles where ints is
 * NULL; their number, or -1 with an exception set. */
static Py_ssize_t read_numbers(PyObject *seq, int *ints, double *doubles, Py_ssize_t max, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL)
        return -1;
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    Py_ssize_t rc = n;
    if (n > max) {
        PyErr_Format(PyExc_ValueError, "%s: at most %zd", what, max);
        rc = -1;
    }
    for (Py_ssize_t i = 0; rc >= 0 && i < n; i++) {
        if (ints == NULL) {
            if (item_double(fast, i, &doubles[i]) < 0)
                rc = -1;
            continue;
        }
        const long v = PyLong_AsLong(PySequence_Fast_GET_ITEM(fast, i));
        if (v == -1 && PyErr_Occurred())
            rc = -1;
        else if (v < INT_MIN || v > INT_MAX) {
            PyErr_Format(PyExc_OverflowError, "%s: %ld is not an index", what, v);
            rc = -1;
        } else
            ints[i] = (int)v;
    }
    Py_DECREF(fast);
    return rc;
}

static Py_ssize_t read_ints(PyObject *seq, int *out, Py_ssize_t max, const char *what)
{
    return read_numbers(seq, out, NULL, max, what);
}

static Py_ssize_t read_doubles(PyObject *seq, double *out, Py_ssize_t max, const char *what)
{
    return read_numbers(seq, NULL, out, max, what);
}

/* The gearmotor's line (stall, slope, limit) of plant/motor.py; 0, or -1 with an
 * exception set. */
static int read_line(PyObject *line, double *stall, double *slope, double *limit)
{
    double l[3];
    if (read_doubles(line, l, 3, "line must be (stall, slope, limit)") != 3) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "line must be (stall, slope, limit)");
        return -1;
    }
    *stall = l[0], *slope = l[1], *limit = l[2];
    return 0;
}

#define CAPI_MAX_JOINTS 64

/* One actual-state request of body (with link velocities and forward kinematics if
 * links); the status or NULL with an exception set. */
static b3handle capi_state(b3handle sm, int body, int links, int ok_status)
{
    b3handle cmd = b3.request_state(sm, body);
    if (links) {
        b3.request_link_velocity(cmd, 1);
        b3.request_forward_kinematics(cmd, 1);
    }
    b3handle status = b3.submit(sm, cmd);
    const int type = b3.status_type(status);
    if (ok_status >= 0 && type != ok_status) {
        PyErr_Format(PyExc_RuntimeError, "the actual-state request of body %d failed (status %d)", body, type);
        return NULL;
    }
    return status;
}

/* The joint coordinates q and rates u of a completed request (the base's pose and
 * twist first: q[0..6], u[0..5]), as b3GetJointState and pybullet's base queries read
 * them; -1 with an exception set where an index is beyond them. */
static int capi_coordinates(b3handle status, const int *qi, const int *ui, Py_ssize_t n, int base,
                            const double **q, const double **u)
{
    int nq = 0, nu = 0;
    if (!b3.actual_state(status, NULL, &nq, &nu, NULL, q, u, NULL) || *q == NULL || *u == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "an actual-state request returned no coordinates");
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        if (qi[i] < 0 || qi[i] >= nq || ui[i] < 0 || ui[i] >= nu) {
            PyErr_Format(PyExc_RuntimeError, "coordinate (q %d, u %d) beyond the body's %d and %d", qi[i], ui[i],
                         nq, nu);
            return -1;
        }
    }
    if (base && (nq < 7 || nu < 6)) {
        PyErr_Format(PyExc_RuntimeError, "a body with %d and %d coordinates has no free base", nq, nu);
        return -1;
    }
    return 0;
}

/* The sensed joints' positions and rates as two tuples into *qs and *us. */
static int sensed_tuples(const double *q, const double *u, const int *qi, const int *ui, Py_ssize_t n,
                         PyObject **qs, PyObject **us)
{
    *qs = PyTuple_New(n);
    *us = PyTuple_New(n);
    if (*qs == NULL || *us == NULL)
        goto fail;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *a = PyFloat_FromDouble(q[qi[i]]), *b = PyFloat_FromDouble(u[ui[i]]);
        if (a == NULL || b == NULL) {
            Py_XDECREF(a);
            Py_XDECREF(b);
            goto fail;
        }
        PyTuple_SET_ITEM(*qs, i, a);
        PyTuple_SET_ITEM(*us, i, b);
    }
    return 0;
fail:
    Py_CLEAR(*qs);
    Py_CLEAR(*us);
    return -1;
}

/* The q and u indices of the same joints into qi and ui; their number or -1. */
static Py_ssize_t read_coordinates(PyObject *qi_obj, PyObject *ui_obj, int *qi, int *ui)
{
    const Py_ssize_t nq = read_ints(qi_obj, qi, CAPI_MAX_JOINTS, "q_indices");
    const Py_ssize_t nu = nq < 0 ? -1 : read_ints(ui_obj, ui, CAPI_MAX_JOINTS, "u_indices");
    if (nu >= 0 && nu != nq) {
        PyErr_SetString(PyExc_ValueError, "q_indices and u_indices disagree");
        return -1;
    }
    return nu;
}

/* The tuple getLinkState(..., 0, 0) gives of link state s: ((COM position), (COM
 * orientation), (local inertial position), (local inertial orientation), (link frame
 * position), (link frame orientation)). */
static PyObject *link_tuple(const b3_link_state *s)
{
    PyObject *t = PyTuple_New(6);
    if (t == NULL)
        return NULL;
    const double *parts[6] = {s->world_position, s->world_orientation, s->local_inertial_position,
                              s->local_inertial_orientation, s->link_frame_position, s->link_frame_orientation};
    const int sizes[6] = {3, 4, 3, 4, 3, 4};
    for (int i = 0; i < 6; i++) {
        PyObject *v = doubles(parts[i], sizes[i]);
        if (v == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, v);
    }
    return t;
}

/* capi_states(client, body, q_indices, u_indices, links) -> (status type, base
 * position, base orientation, base linear velocity, base angular velocity, joint
 * positions, joint rates, link states): one request without link velocities or
 * forward kinematics (it changes nothing in the world), read as steps_capi and
 * measure_capi read theirs. plant/pybullet_capi.py compares it with pybullet's
 * getBasePositionAndOrientation, getBaseVelocity, getJointStates and
 * getLinkStates(..., 0, 0) to tell that the C path reads the world the Python one does. */
static PyObject *capi_states(PyObject *self, PyObject *args)
{
    (void)self;
    int client, body;
    PyObject *qi_obj, *ui_obj, *links_obj;
    if (!PyArg_ParseTuple(args, "iiOOO:capi_states", &client, &body, &qi_obj, &ui_obj, &links_obj))
        return NULL;
    int qi[CAPI_MAX_JOINTS], ui[CAPI_MAX_JOINTS], links[CAPI_MAX_JOINTS];
    const Py_ssize_t nj = read_coordinates(qi_obj, ui_obj, qi, ui);
    const Py_ssize_t nl = nj < 0 ? -1 : read_ints(links_obj, links, CAPI_MAX_JOINTS, "links");
    if (nl < 0)
        return NULL;
    b3handle sm = capi_client(client);
    if (sm == NULL)
        return NULL;
    b3handle status = capi_state(sm, body, 0, -1);
    const double *q, *u;
    if (capi_coordinates(status, qi, ui, nj, 1, &q, &u) < 0)
        return NULL;
    PyObject *qs = NULL, *us = NULL, *ls = PyList_New(nl);
    if (ls == NULL || sensed_tuples(q, u, qi, ui, nj, &qs, &us) < 0)
        goto fail;
    for (Py_ssize_t i = 0; i < nl; i++) {
        b3_link_state st;
        if (!b3.link_state(sm, status, links[i], &st)) {
            PyErr_Format(PyExc_RuntimeError, "link %d: no state", links[i]);
            goto fail;
        }
        PyObject *t = link_tuple(&st);
        if (t == NULL)
            goto fail;
        PyList_SET_ITEM(ls, i, t);
    }
    return Py_BuildValue("(iNNNNNNN)", b3.status_type(status), doubles(q, 3), doubles(q + 3, 4), doubles(u, 3),
                         doubles(u + 3, 3), qs, us, ls);
fail:
    Py_XDECREF(qs);
    Py_XDECREF(us);
    Py_XDECREF(ls);
    return NULL;
}

/* measure_capi(client, body, links, q_indices, u_indices, ok_status) -> (base position,
 * base orientation, base linear velocity, base angular velocity, [(link frame
 * position, link frame orientation, linear velocity, angular velocity) per link],
 * joint positions, joint rates): what CfmmrPlant._measure and _measure_chain read with
 * getBasePositionAndOrientation, getBaseVelocity, getLinkState(s)(body, link(s), 1, 1)
 * and getJointStates, from one request with link velocities and forward kinematics
 * (those of getLinkState; the other queries read nothing they change). */
static PyObject *measure_capi(PyObject *self, PyObject *args)
{
    (void)self;
    int client, body, ok_status;
    PyObject *links_obj, *qi_obj, *ui_obj;
    if (!PyArg_ParseTuple(args, "iiOOOi:measure_capi", &client, &body, &links_obj, &qi_obj, &ui_obj, &ok_status))
        return NULL;
    int qi[CAPI_MAX_JOINTS], ui[CAPI_MAX_JOINTS], links[CAPI_MAX_JOINTS];
    const Py_ssize_t nj = read_coordinates(qi_obj, ui_obj, qi, ui);
    const Py_ssize_t nl = nj < 0 ? -1 : read_ints(links_obj, links, CAPI_MAX_JOINTS, "links");
    if (nl < 0)
        return NULL;
    b3handle sm = capi_client(client);
    if (sm == NULL)
        return NULL;
    b3handle status = capi_state(sm, body, 1, ok_status);
    if (status == NULL)
        return NULL;
    const double *q, *u;
    if (capi_coordinates(status, qi, ui, nj, 1, &q, &u) < 0)
        return NULL;
    PyObject *qs = NULL, *us = NULL, *poses = PyList_New(nl);
    if (poses == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < nl; i++) {
        b3_link_state st;
        if (!b3.link_state(sm, status, links[i], &st)) {
            PyErr_Format(PyExc_RuntimeError, "link %d: no state", links[i]);
            goto fail;
        }
        PyObject *pose = Py_BuildValue("(NNNN)", doubles(st.link_frame_position, 3),
                                       doubles(st.link_frame_orientation, 4), doubles(st.linear_velocity, 3),
                                       doubles(st.angular_velocity, 3));
        if (pose == NULL)
            goto fail;
        PyList_SET_ITEM(poses, i, pose);
    }
    if (sensed_tuples(q, u, qi, ui, nj, &qs, &us) < 0)
        goto fail;
    return Py_BuildValue("(NNNNNNN)", doubles(q, 3), doubles(q + 3, 4), doubles(u, 3), doubles(u + 3, 3), poses,
                         qs, us);
fail:
    Py_DECREF(poses);
    return NULL;
}

/* steps_capi(n, client, body, sensed_q, sensed_u, controlled_dofs, mode, world, tau, k,
 *            c, line, contact, external, ok_status): `steps` through the C API. sensed_q
 * and sensed_u are the sensed joints' q and u indices (pybullet.getJointInfo [3] and
 * [4]), controlled_dofs the u indices of the controlled joints in their order; ok_status the status type of a completed
 * actual-state request (plant/pybullet_capi.py). Per physics step: one actual-state
 * request (the sensed joints' states and, with the contact law, the wheels' link
 * states with velocities and forward kinematics: what getJointStates and
 * getLinkStates(..., 1, 1) read, in one), the law and per axle one force and one
 * torque command (or the held external torques), one TORQUE_CONTROL command and one
 * step. */
static PyObject *steps_capi(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t n;
    int client, body, mode, world, ok_status;
    PyObject *sensed_obj, *sensed_u_obj, *dofs_obj, *tau_obj, *k_obj, *c_obj, *line, *contact, *external;
    if (!PyArg_ParseTuple(args, "niiOOOiiOOOOOO!i:steps_capi", &n, &client, &body, &sensed_obj, &sensed_u_obj,
                          &dofs_obj, &mode, &world, &tau_obj, &k_obj, &c_obj, &line, &contact, &PyDict_Type,
                          &external, &ok_status))
        return NULL;
    if (contact != Py_None && (!PyTuple_Check(contact) || PyTuple_GET_SIZE(contact) != 5)) {
        PyErr_SetString(PyExc_ValueError, "steps_capi: contact must be None or a 5-tuple");
        return NULL;
    }
    int sensed[CAPI_MAX_JOINTS], sensed_u[CAPI_MAX_JOINTS], dofs[CAPI_MAX_JOINTS];
    double tau[CAPI_MAX_JOINTS], stiff[CAPI_MAX_JOINTS], damp[CAPI_MAX_JOINTS];
    const Py_ssize_t ns = read_coordinates(sensed_obj, sensed_u_obj, sensed, sensed_u);
    const Py_ssize_t nd = ns < 0 ? -1 : read_ints(dofs_obj, dofs, CAPI_MAX_JOINTS, "controlled_dofs");
    const Py_ssize_t nt = nd < 0 ? -1 : read_doubles(tau_obj, tau, CAPI_MAX_JOINTS, "tau");
    const Py_ssize_t m = nt < 0 ? -1 : read_doubles(k_obj, stiff, CAPI_MAX_JOINTS, "k");
    const Py_ssize_t mc = m < 0 ? -1 : read_doubles(c_obj, damp, CAPI_MAX_JOINTS, "c");
    if (mc < 0)
        return NULL;
    const int motor = line != Py_None;
    double stall = 0.0, slope = 0.0, limit = 0.0;
    if (motor && read_line(line, &stall, &slope, &limit) < 0)
        return NULL;
    if (mc != m || nd != nt + m || ns < m || (motor && ns < nt + m)) {
        PyErr_SetString(PyExc_ValueError, "steps_capi: sensed, controlled_dofs, tau, k and c disagree");
        return NULL;
    }
    /* The contact law's wheels and axles, its buffers and the held external torques. */
    int wheels[MAX_WHEELS], axles[MAX_AXLES], n_wheels = 0, n_axles = 0;
    Py_buffer pv, hv, lv;
    int buffers = 0;
    double axle_extra[MAX_AXLES][3];
    int has_extra[MAX_AXLES] = {0};
    int held_links[CAPI_MAX_JOINTS];
    double held[CAPI_MAX_JOINTS][3];
    Py_ssize_t n_held = 0;
    memset(axle_extra, 0, sizeof axle_extra);
    if (contact != Py_None) {
        const Py_ssize_t nw = read_ints(PyTuple_GET_ITEM(contact, 0), wheels, MAX_WHEELS, "wheel_links");
        const Py_ssize_t na = nw < 0 ? -1 : read_ints(PyTuple_GET_ITEM(contact, 1), axles, MAX_AXLES, "axle_links");
        if (na < 0)
            return NULL;
        if (nw < 2 || nw != 2 * na) {
            PyErr_SetString(PyExc_ValueError, "steps_capi: the contact law's axles and wheel_links disagree");
            return NULL;
        }
        n_wheels = (int)nw;
        n_axles = (int)na;
        if (nt > n_wheels) {
            PyErr_SetString(PyExc_ValueError, "steps_capi: more wheel commands than the contact law's wheels");
            return NULL;
        }
        if (law_buffers(PyTuple_GET_ITEM(contact, 2), PyTuple_GET_ITEM(contact, 3), PyTuple_GET_ITEM(contact, 4),
                        n_wheels, &pv, &hv, &lv) < 0)
            return NULL;
        buffers = 1;
    }
    {
        Py_ssize_t pos = 0;
        PyObject *key, *value;
        while (PyDict_Next(external, &pos, &key, &value)) {
            const long link = PyLong_AsLong(key);
            double e[3];
            if ((link == -1 && PyErr_Occurred()) || read_doubles(value, e, 3, "an external torque") != 3) {
                if (!PyErr_Occurred())
                    PyErr_SetString(PyExc_ValueError, "an external torque needs 3 components");
                goto fail;
            }
            int axle = -1;
            for (int a = 0; a < n_axles; a++)
                if (axles[a] == (int)link)
                    axle = a;
            if (contact != Py_None) {
                /* summed into that axle's torque, as apply_contact does; a held torque
                 * on another link is not applied with the law (the Python loop's rule) */
                if (axle >= 0) {
                    has_extra[axle] = 1;
                    axle_extra[axle][0] = e[0];
                    axle_extra[axle][1] = e[1];
                    axle_extra[axle][2] = e[2];
                }
            } else {
                if (n_held == CAPI_MAX_JOINTS) {
                    PyErr_SetString(PyExc_ValueError, "steps_capi: too many external torques");
                    goto fail;
                }
                held_links[n_held] = (int)link;
                memcpy(held[n_held], e, sizeof e);
                n_held++;
            }
        }
    }
    b3handle sm = capi_client(client);
    if (sm == NULL)
        goto fail;
    const int query = ns > 0 || n_wheels > 0;
    for (Py_ssize_t step = 0; step < n; step++) {
        double q[CAPI_MAX_JOINTS], qd[CAPI_MAX_JOINTS], resisting[MAX_WHEELS];
        if (query) {
            b3handle status = capi_state(sm, body, n_wheels > 0, ok_status);
            if (status == NULL)
                goto fail;
            const double *qa, *ua;
            if (capi_coordinates(status, sensed, sensed_u, ns, 0, &qa, &ua) < 0)
                goto fail;
            for (Py_ssize_t i = 0; i < ns; i++) {
                q[i] = qa[sensed[i]];
                qd[i] = ua[sensed_u[i]];
            }
            if (n_wheels > 0) {
                wheel_state w[MAX_WHEELS];
                for (int k = 0; k < n_wheels; k++) {
                    b3_link_state s;
                    if (!b3.link_state(sm, status, wheels[k], &s)) {
                        PyErr_Format(PyExc_RuntimeError, "link %d: no state", wheels[k]);
                        goto fail;
                    }
                    memcpy(w[k].p, s.world_position, sizeof w[k].p);
                    memcpy(w[k].q, s.world_orientation, sizeof w[k].q);
                    memcpy(w[k].lin, s.linear_velocity, sizeof w[k].lin);
                    memcpy(w[k].ang, s.angular_velocity, sizeof w[k].ang);
                }
                double values[9 * MAX_AXLES];
                law_forces(pv.buf, w, n_wheels, hv.buf, lv.buf, values, resisting);
                for (int a = 0; a < n_axles; a++) {
                    double *v = values + 9 * a;
                    if (has_extra[a]) {     /* only then: -0.0 + 0.0 would change a sign bit */
                        v[6] = v[6] + axle_extra[a][0];
                        v[7] = v[7] + axle_extra[a][1];
                        v[8] = v[8] + axle_extra[a][2];
                    }
                    b3handle cmd = b3.force_command(sm);
                    b3.force(cmd, body, axles[a], v, v + 3, world);
                    b3.submit(sm, cmd);
                    cmd = b3.force_command(sm);
                    b3.torque(cmd, body, axles[a], v + 6, world);
                    b3.submit(sm, cmd);
                }
            }
        }
        for (Py_ssize_t i = 0; i < n_held; i++) {
            b3handle cmd = b3.force_command(sm);
            b3.torque(cmd, body, held_links[i], held[i], world);
            b3.submit(sm, cmd);
        }
        /* joint_torques: the motor line, the resisting torques, the frame springs. */
        b3handle control = b3.control(sm, body, mode);
        for (Py_ssize_t i = 0; i < nt; i++) {
            double t = tau[i];
            if (motor)
                t = motor_line(t, qd[i], stall, slope, limit);
            if (n_wheels > 0)
                t = t - resisting[i];
            b3.control_force(control, dofs[i], t);
        }
        for (Py_ssize_t j = 0; j < m; j++)
            b3.control_force(control, dofs[nt + j], -stiff[j] * q[ns - m + j] - damp[j] * qd[ns - m + j]);
        b3.submit(sm, control);
        b3.submit(sm, b3.step(sm));
    }
    if (buffers) {
        PyBuffer_Release(&pv);
        PyBuffer_Release(&hv);
        PyBuffer_Release(&lv);
    }
    Py_RETURN_NONE;
fail:
    if (buffers) {
        PyBuffer_Release(&pv);
        PyBuffer_Release(&hv);
        PyBuffer_Release(&lv);
    }
    return NULL;
}
#endif

static PyMethodDef methods[] = {
    {"joint_torques", joint_torques, METH_VARARGS,
     "joint_torques(states, commands, resisting, stiffness, damping, line) -> the wheel and frame joint "
     "torques of one physics step (plant/motor.py joint_torques)"},
    {"apply", contact_apply, METH_VARARGS,
     "apply(states, params, hist, last) -> per axle force, centre, torque; the wheel torques"},
    {"steps", steps, METH_VARARGS,
     "steps(n, calls, body, client, sensed, controlled, mode, world, tau, k, c, line, contact, external): "
     "n physics steps of CfmmrPlant.step's loop (plant/cfmmr_plant.py _steps_python)"},
#ifndef _WIN32
    {"capi_bind", capi_bind, METH_VARARGS,
     "capi_bind(path, get_physics_client_address): bind the PyBullet C API of the loaded extension at path"},
    {"capi_states", capi_states, METH_VARARGS,
     "capi_states(client, body, q_indices, u_indices, links) -> (status type, base pose and twist, joint "
     "positions and rates, link states) through the C API"},
    {"steps_capi", steps_capi, METH_VARARGS,
     "steps_capi(n, client, body, sensed_q, sensed_u, controlled_dofs, mode, world, tau, k, c, line, contact, "
     "external, ok_status): steps through the PyBullet C API"},
    {"measure_capi", measure_capi, METH_VARARGS,
     "measure_capi(client, body, links, q_indices, u_indices, ok_status) -> the base, the links and the joints "
     "as CfmmrPlant._measure reads them, through the PyBullet C API"},
#endif
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_contact",
    "The wheel-terrain contact law of plant/contact.py in C (same bits as the Python one).",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__contact(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && PyModule_AddIntConstant(m, "PARAM_COUNT", P_COUNT) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
