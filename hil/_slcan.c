/* The gateway's per-cycle SLCAN frame paths (hil/can_compat.py) and the strain
 * board's little-endian signal decoding (hil/signal_codec.py) as a CPython
 * extension: the same steps in the same order as the Python paths, which stay the
 * reference (tests/hil/test_frame_paths.py runs both on hand-checked lines and on
 * random ones, bit for bit). Why C: at 100 Hz the loop's caches are cold after each
 * 10 ms sleep, and the Python paths cost about 4x their warm time there; one C call
 * per cycle touches far less memory (bench/hil/bench_frames.py, bench/RESULTS.md).
 * Nothing here allocates a buffer: lines are parsed in the caller's bytearray and
 * formatted into the caller's preallocated one.
 *
 * dispatch(buf, cap, table, msg, now, fast=None) -> (frames, frames without a handler, bytes used)
 *   Every complete line of buf (a bytearray, not resized meanwhile: the buffer
 *   export forbids it), at most cap frames: a line holding BEL (an error reply) is
 *   skipped up to the BEL, acknowledgements and other replies are skipped, and
 *   each data or remote frame (t, T, r, R) is written into the one reused
 *   can.Message msg (arbitration_id, is_extended_id, is_remote_frame, dlc, data as
 *   new bytes) and handed to table[arbitration_id](msg, now). A malformed frame
 *   line (not hex, DLC beyond 8, shorter than its DLC) raises ValueError.
 *   fast (hil/feedback_block.py FeedbackBlock.fast_args): the cyclic feedback of the
 *   ODrive axes decoded here, straight into the block's preallocated per-axis arrays,
 *   with the steps and rounding of OdriveProfile.on_frame, accept_feedback and
 *   AxisState.update_position: (ids, d, i, p, names, states), ids an int16 array of
 *   2048 entries (an 11-bit id's slot * 4 + kind, kind 1 Encoder_Estimates, 2 Heartbeat,
 *   3 a signal reader's frame, its index in readers; -1 none), d / i / p the block's
 *   doubles, integers and parameters, names the Axis_State names (dict), states the
 *   slots' AxisState objects, readers the signal readers' specs (at reader_frame). A frame this path
 *   does not take as it is (a remote frame, a short one, a reading the bounds refuse,
 *   an Axis_State without a name) goes to its Python handler, which stays the
 *   reference (tests/hil/test_feedback_block.py compares the two bit for bit).
 *
 * feed(fast, msg, now) -> True if taken
 *   One received can.Message (a transport without the bulk receive: socketcan, virtual)
 *   through the same fast path; False leaves it to its Python handler.
 *
 * health(d, i, p, plan, now, active, frozen, h, warn, high, valid, age, out) -> mask
 *   Gateway._evaluate's per-axis work for the block's axes: plan a tuple of
 *   (axis index, slot, conditioner); age[axis] = now - pos_time, valid[axis] (a list:
 *   True / False), jump and rejected_now cleared, out[0] the largest age of an axis
 *   with feedback; while active, bit axis of the mask is set where the Python checks
 *   must run (stale, frozen, heartbeat lost, Axis_Error, not CLOSED_LOOP, saturated
 *   too long): they name the fault, and a cycle without one runs no Python per axis.
 *
 * put_torques(out, n, ids, taus) -> end, -1 if out is too short, -2 if a torque overflows float32
 *   The cycle's ODrive Set_Input_Torque lines in one call (at the function).
 *
 * pull(out, plan, d, age, row) -> None
 *   The gateway slave's outputs into the master's buffer (hil/slave.py bind; the
 *   kinds at the function).
 *
 * put_frame(out, n, arbitration_id, dlc, extended, data) -> end, or -1 if out is too short
 *   The SLCAN line "t" + 3 hex digits ("T" + 8) + the DLC digit + the first dlc
 *   bytes of data in upper-case hex + CR, written into the bytearray out at n.
 *
 * le_decode(data, length, fields, out) -> out, or None if data is shorter than length
 *   The little-endian integer payload (its first length <= 8 bytes) cut into the
 *   fields of signal_codec.LittleEndianDecoder (name, shift, mask, sign bit, span,
 *   kind, scale, offset, convert) into the dict out: kind 0 the raw integer,
 *   kind 1 raw * scale + offset (in C doubles when both are floats, the same
 *   rounding as Python's: compiled without fused multiply-add), kind 2
 *   convert(raw, False). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>
#include <math.h>
#include <limits.h>

static PyObject *s_arbitration_id, *s_is_extended_id, *s_is_remote_frame, *s_dlc, *s_data;

static int hexval(unsigned char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

static int parse_hex(const unsigned char *p, Py_ssize_t n, unsigned long *out)
{
    unsigned long v = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        int d = hexval(p[i]);
        if (d < 0) return -1;
        v = v << 4 | (unsigned long)d;
    }
    *out = v;
    return 0;
}

static void malformed(const unsigned char *line, Py_ssize_t len)
{
    PyObject *text = PyBytes_FromStringAndSize((const char *)line, len);
    if (text != NULL) {
        PyErr_Format(PyExc_ValueError, "malformed SLCAN frame line %R", text);
        Py_DECREF(text);
    }
}


/* The FeedbackBlock layout (hil/feedback_block.py: the same constants). */
enum { D_Q, D_QD, D_POS_TIME, D_PCT, D_R0, D_R1, D_HB_TIME, ND };
enum { I_FB_COUNT, I_HB_COUNT, I_JUMP, I_REJ, I_HAS_RAW, I_RESETS, I_DRIVE_ERRORS, I_DRIVE_READY,
       I_HB_ERR, I_HB_STATE, I_HB_PROC, I_HB_RX, NI };
enum { P_K, P_MAX_SPEED, P_MAX_POS, P_JUMP_RAD, P_FB_TIMEOUT, P_HB_TIMEOUT, NP };
#define FAST_IDS 2048
#define AXIS_STATE_CLOSED_LOOP 8

static PyObject *s_drive_status, *s_saturated_cycles, *s_mode, *s_q, *s_counter, *s_time;
static int le_fields(const unsigned char *d, Py_ssize_t length, PyObject *fields, PyObject *out);

typedef struct {
    Py_buffer ids, d, i, p;
    int16_t *id;
    double *dd, *pp;
    long long *ii;
    Py_ssize_t slots;
    PyObject *names, *states, *readers;
} Fast;

static void fast_release(Fast *f)
{
    if (f->ids.obj) PyBuffer_Release(&f->ids);
    if (f->d.obj) PyBuffer_Release(&f->d);
    if (f->i.obj) PyBuffer_Release(&f->i);
    if (f->p.obj) PyBuffer_Release(&f->p);
}

/* The block's three arrays, checked against each other (a hostile caller cannot
 * make a slot index reach past them). */
static int block_views(PyObject *d, PyObject *i, PyObject *p, Fast *f)
{
    if (PyObject_GetBuffer(d, &f->d, PyBUF_FORMAT) < 0) return -1;
    if (PyObject_GetBuffer(i, &f->i, PyBUF_FORMAT) < 0) return -1;
    if (PyObject_GetBuffer(p, &f->p, PyBUF_FORMAT) < 0) return -1;
    if (f->d.itemsize != 8 || strcmp(f->d.format, "d") || f->p.itemsize != 8 || strcmp(f->p.format, "d")
        || f->i.itemsize != 8 || (strcmp(f->i.format, "q") && strcmp(f->i.format, "l"))) {
        PyErr_SetString(PyExc_TypeError, "feedback block: arrays of 'd', 'q' and 'd' expected");
        return -1;
    }
    Py_ssize_t n = f->d.len / (8 * ND);
    if (f->i.len / (8 * NI) < n) n = f->i.len / (8 * NI);
    if (f->p.len / (8 * NP) < n) n = f->p.len / (8 * NP);
    f->slots = n;
    f->dd = (double *)f->d.buf;
    f->ii = (long long *)f->i.buf;
    f->pp = (double *)f->p.buf;
    return 0;
}

static int fast_open(PyObject *fast, Fast *f)
{
    memset(f, 0, sizeof *f);
    PyObject *ids, *d, *i, *p;
    if (!PyTuple_Check(fast) || !PyArg_ParseTuple(fast, "OOOOO!O!O!", &ids, &d, &i, &p, &PyDict_Type, &f->names,
                                                  &PyTuple_Type, &f->states, &PyTuple_Type, &f->readers)) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "dispatch: fast must be a tuple or None");
        return -1;
    }
    if (PyObject_GetBuffer(ids, &f->ids, PyBUF_FORMAT) < 0) return -1;
    if (f->ids.itemsize != 2 || strcmp(f->ids.format, "h") || f->ids.len != 2 * FAST_IDS) {
        PyErr_SetString(PyExc_TypeError, "dispatch: fast ids must be an int16 array of 2048 entries");
        return -1;
    }
    f->id = (int16_t *)f->ids.buf;
    if (block_views(d, i, p, f) < 0) return -1;
    if (PyTuple_GET_SIZE(f->states) < f->slots) f->slots = PyTuple_GET_SIZE(f->states);
    return 0;
}

static uint32_t le32(const unsigned char *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static double le_float32(const unsigned char *b)
{
    uint32_t u = le32(b);
    float x;
    memcpy(&x, &u, 4);
    return (double)x;
}


/* A signal reader's frame (hil/profiles/dbc.py SignalReader.on_frame with its
 * LittleEndianDecoder): spec (reader, fields, decoded, length, counter or None, bits,
 * map, values), map a tuple of (port, signal, scale, offset) with float scale and
 * offset. 1 taken, 0 the reader's own on_frame (a short frame, a counter out of
 * sequence, a value that is not a number: decoding again gives the same dict). */
static int reader_frame(PyObject *spec, int dlc, const unsigned char *data, PyObject *now)
{
    PyObject *reader, *fields, *decoded, *counter, *map, *values;
    Py_ssize_t length;
    int bits;
    if (!PyTuple_Check(spec) || !PyArg_ParseTuple(spec, "OO!O!nOiO!O!", &reader, &PyTuple_Type, &fields,
                                                  &PyDict_Type, &decoded, &length, &counter, &bits,
                                                  &PyTuple_Type, &map, &PyDict_Type, &values)) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "dispatch: a reader spec is not a tuple");
        return -1;
    }
    if (length < 0 || length > 8 || dlc < length || (counter != Py_None && (bits < 1 || bits > 62)))
        return 0;
    if (le_fields(data, length, fields, decoded) < 0)
        return -1;
    PyObject *newc = NULL;
    if (counter != Py_None) {
        PyObject *cv = PyDict_GetItemWithError(decoded, counter);     /* borrowed */
        if (cv == NULL || !PyLong_CheckExact(cv))
            return PyErr_Occurred() ? -1 : 0;
        long long c = PyLong_AsLongLong(cv);
        if (c == -1 && PyErr_Occurred()) { PyErr_Clear(); return 0; }
        PyObject *lastobj = PyObject_GetAttr(reader, s_counter);
        if (lastobj == NULL) return -1;
        long long last = PyLong_CheckExact(lastobj) ? PyLong_AsLongLong(lastobj) : LLONG_MIN;
        Py_DECREF(lastobj);
        if (last == LLONG_MIN || (last == -1 && PyErr_Occurred())) { PyErr_Clear(); return 0; }
        if (last >= 0) {                               /* _counter_ok: 0 < (new - last) mod 2^bits <= 2^(bits-1) */
            long long mod = 1LL << bits;
            if (c > (1LL << 62) || c < -(1LL << 62) || last > (1LL << 62)) return 0;
            long long dd = (c - last) % mod;
            if (dd < 0) dd += mod;
            if (!(0 < dd && dd <= mod / 2))
                return 0;                              /* rejected: counted by the reader itself */
        }
        newc = cv;
    }
    Py_ssize_t nm = PyTuple_GET_SIZE(map);
    double vals[32];
    if (nm > 32) return 0;
    for (Py_ssize_t k = 0; k < nm; k++) {             /* every value first: nothing set on a refusal */
        PyObject *e = PyTuple_GET_ITEM(map, k);
        if (!PyTuple_Check(e) || PyTuple_GET_SIZE(e) != 4) return 0;
        PyObject *sig = PyTuple_GET_ITEM(e, 1), *scale = PyTuple_GET_ITEM(e, 2), *offset = PyTuple_GET_ITEM(e, 3);
        if (!PyFloat_CheckExact(scale) || !PyFloat_CheckExact(offset)) return 0;
        PyObject *v = PyDict_GetItemWithError(decoded, sig);           /* borrowed */
        if (v == NULL || !(PyFloat_CheckExact(v) || PyLong_CheckExact(v)))
            return PyErr_Occurred() ? -1 : 0;
        double x = PyFloat_AsDouble(v);                /* float(v); an int beyond a double raises there too */
        if (x == -1.0 && PyErr_Occurred()) { PyErr_Clear(); return 0; }
        vals[k] = x * PyFloat_AS_DOUBLE(scale) + PyFloat_AS_DOUBLE(offset);
    }
    if (newc != NULL && PyObject_SetAttr(reader, s_counter, newc) < 0)
        return -1;
    for (Py_ssize_t k = 0; k < nm; k++) {
        PyObject *x = PyFloat_FromDouble(vals[k]);
        if (x == NULL) return -1;
        int rc = PyDict_SetItem(values, PyTuple_GET_ITEM(PyTuple_GET_ITEM(map, k), 0), x);
        Py_DECREF(x);
        if (rc < 0) return -1;
    }
    return PyObject_SetAttr(reader, s_time, now) < 0 ? -1 : 1;
}

/* 1: taken here; 0: the Python handler's (the frame left as it is); -1: an error set. */
static int fast_frame(Fast *f, int entry, int remote, int dlc, const unsigned char *data, double now, PyObject *nowobj)
{
    Py_ssize_t k = entry >> 2;
    int kind = entry & 3;
    if (kind == 3)                                     /* a signal reader's: k indexes readers */
        return k < 0 || k >= PyTuple_GET_SIZE(f->readers) || remote ? 0
            : reader_frame(PyTuple_GET_ITEM(f->readers, k), dlc, data, nowobj);
    if (k < 0 || k >= f->slots || remote)
        return 0;
    double *d = f->dd + k * ND, *p = f->pp + k * NP;
    long long *i = f->ii + k * NI;
    if (kind == 1) {                                   /* Encoder_Estimates: pos, vel (float32) */
        if (dlc < 8) return 0;
        double r0 = le_float32(data), r1 = le_float32(data + 4);
        double K = p[P_K], q = K * r0, qd = K * r1;
        if (!(isfinite(q) && isfinite(qd) && fabs(qd) <= p[P_MAX_SPEED] && fabs(q) <= p[P_MAX_POS]))
            return 0;                                  /* refused: counted and named by the reference */
        if (i[I_FB_COUNT] && isfinite(d[D_Q])) {
            double dt = now - d[D_POS_TIME];
            if (1e-3 > dt) dt = 1e-3;                  /* max(now - pos_time, 1e-3) */
            int jump = fabs(q - d[D_Q]) > p[P_JUMP_RAD] + 2.0 * fabs(qd) * dt;
            i[I_JUMP] = jump;
            if (jump) i[I_RESETS]++;
        }
        /* raw != self.raw and not same_payload(raw, self.raw): () differs from any pair */
        int same = i[I_HAS_RAW]
            && !(r0 != d[D_R0] && (r0 == r0 || d[D_R0] == d[D_R0]))
            && !(r1 != d[D_R1] && (r1 == r1 || d[D_R1] == d[D_R1]));
        if (!same) d[D_PCT] = now;
        d[D_R0] = r0; d[D_R1] = r1; i[I_HAS_RAW] = 1;
        d[D_Q] = q; d[D_QD] = qd;
        d[D_POS_TIME] = now;
        i[I_FB_COUNT]++;
        return 1;
    }
    if (kind == 2) {                                   /* Heartbeat: Axis_Error, Axis_State, Procedure_Result */
        if (dlc < 7) return 0;
        uint32_t err = le32(data);
        int state = data[4], proc = data[5];
        PyObject *key = PyLong_FromLong(state);        /* 0..255: CPython's cached small ints */
        if (key == NULL) return -1;
        PyObject *name = PyDict_GetItemWithError(f->names, key);   /* borrowed */
        Py_DECREF(key);
        if (name == NULL)
            return PyErr_Occurred() ? -1 : 0;          /* an unnamed state: str(state) in the reference */
        if (PyObject_SetAttr(PyTuple_GET_ITEM(f->states, k), s_drive_status, name) < 0)
            return -1;
        i[I_HB_ERR] = err; i[I_HB_STATE] = state; i[I_HB_PROC] = proc;
        if (now != d[D_HB_TIME]) i[I_HB_RX]++;
        d[D_HB_TIME] = now;
        i[I_HB_COUNT]++;
        i[I_DRIVE_ERRORS] = err;
        i[I_DRIVE_READY] = state == AXIS_STATE_CLOSED_LOOP && err == 0;
        return 1;
    }
    return 0;
}

static PyObject *dispatch(PyObject *self, PyObject *args)
{
    PyObject *bufobj, *table, *msg, *now, *fastobj = Py_None;
    Py_ssize_t cap;
    if (!PyArg_ParseTuple(args, "OnO!OO|O", &bufobj, &cap, &PyDict_Type, &table, &msg, &now, &fastobj))
        return NULL;
    Fast fast;
    memset(&fast, 0, sizeof fast);
    int use_fast = fastobj != Py_None;
    double tnow = 0.0;
    if (use_fast) {
        tnow = PyFloat_AsDouble(now);
        if ((tnow == -1.0 && PyErr_Occurred()) || fast_open(fastobj, &fast) < 0) {
            fast_release(&fast);
            return NULL;
        }
    }
    Py_buffer view;
    if (PyObject_GetBuffer(bufobj, &view, PyBUF_SIMPLE) < 0) {
        if (use_fast) fast_release(&fast);
        return NULL;
    }
    const unsigned char *b = (const unsigned char *)view.buf;
    Py_ssize_t len = view.len, start = 0, n = 0, unknown = 0;
    PyObject *result = NULL;
    while (n < cap) {
        const unsigned char *cr = memchr(b + start, '\r', (size_t)(len - start));
        if (cr == NULL)
            break;
        Py_ssize_t end = cr - b;
        const unsigned char *bel = memchr(b + start, 7, (size_t)(end - start));
        if (bel != NULL) {                 /* an error reply inside: skip up to it */
            start = bel - b + 1;
            continue;
        }
        unsigned char kind = b[start];
        Py_ssize_t lo;
        int ext;
        if (start == end) {                /* an empty line: an acknowledgement */
            start = end + 1;
            continue;
        }
        if (kind == 't' || kind == 'r') {
            lo = start + 4; ext = 0;
        } else if (kind == 'T' || kind == 'R') {
            lo = start + 9; ext = 1;
        } else {                           /* 'z', 'Z' or another reply */
            start = end + 1;
            continue;
        }
        int remote = kind == 'r' || kind == 'R';
        unsigned long cid;
        if (lo >= end || parse_hex(b + start + 1, lo - start - 1, &cid) < 0)
            { malformed(b + start, end - start); goto done; }
        int dlc = (int)b[lo] - '0';
        if (dlc < 0 || dlc > 8 || (!remote && lo + 1 + 2 * dlc > end))
            { malformed(b + start, end - start); goto done; }
        unsigned char data[8];
        if (!remote) {
            for (int i = 0; i < dlc; i++) {
                int hi = hexval(b[lo + 1 + 2 * i]), lw = hexval(b[lo + 2 + 2 * i]);
                if (hi < 0 || lw < 0) { malformed(b + start, end - start); goto done; }
                data[i] = (unsigned char)(hi << 4 | lw);
            }
        }
        start = end + 1;
        n++;
        if (use_fast && cid < FAST_IDS && fast.id[cid] >= 0) {
            int taken = fast_frame(&fast, fast.id[cid], remote, dlc, data, tnow, now);
            if (taken < 0) goto done;
            if (taken) continue;
        }
        PyObject *id = PyLong_FromUnsignedLong(cid);
        PyObject *d = id ? PyBytes_FromStringAndSize((const char *)data, remote ? 0 : dlc) : NULL;
        PyObject *dl = d ? PyLong_FromLong(dlc) : NULL;
        int bad = dl == NULL
            || PyObject_SetAttr(msg, s_arbitration_id, id) < 0
            || PyObject_SetAttr(msg, s_is_extended_id, ext ? Py_True : Py_False) < 0
            || PyObject_SetAttr(msg, s_is_remote_frame, remote ? Py_True : Py_False) < 0
            || PyObject_SetAttr(msg, s_dlc, dl) < 0
            || PyObject_SetAttr(msg, s_data, d) < 0;
        Py_XDECREF(d);
        Py_XDECREF(dl);
        if (bad) { Py_XDECREF(id); goto done; }
        PyObject *handler = PyDict_GetItemWithError(table, id);   /* borrowed */
        Py_DECREF(id);
        if (handler == NULL) {
            if (PyErr_Occurred()) goto done;
            unknown++;
            continue;
        }
        Py_INCREF(handler);
        PyObject *r = PyObject_CallFunctionObjArgs(handler, msg, now, NULL);
        Py_DECREF(handler);
        if (r == NULL) goto done;
        Py_DECREF(r);
    }
    result = Py_BuildValue("nnn", n, unknown, start);
done:
    PyBuffer_Release(&view);
    if (use_fast) fast_release(&fast);
    return result;
}

static const char HEX[] = "0123456789ABCDEF";

static PyObject *put_frame(PyObject *self, PyObject *args)
{
    PyObject *out, *data;
    Py_ssize_t n;
    unsigned long cid;
    int dlc, ext;
    if (!PyArg_ParseTuple(args, "O!nkipO", &PyByteArray_Type, &out, &n, &cid, &dlc, &ext, &data))
        return NULL;
    if (dlc < 0 || dlc > 8) {
        PyErr_Format(PyExc_ValueError, "DLC %d out of range 0..8", dlc);
        return NULL;
    }
    Py_buffer view;
    if (PyObject_GetBuffer(data, &view, PyBUF_SIMPLE) < 0)
        return NULL;
    if (view.len < dlc) {
        PyBuffer_Release(&view);
        PyErr_Format(PyExc_ValueError, "%zd data bytes for DLC %d", view.len, dlc);
        return NULL;
    }
    int idlen = ext ? 8 : 3;
    Py_ssize_t m = n + 1 + idlen + 1 + 2 * dlc + 1;
    if (n < 0 || m > PyByteArray_GET_SIZE(out)) {
        PyBuffer_Release(&view);
        return PyLong_FromLong(-1);
    }
    char *p = PyByteArray_AS_STRING(out) + n;
    *p++ = ext ? 'T' : 't';
    for (int i = idlen - 1; i >= 0; i--)
        *p++ = HEX[(cid >> (4 * i)) & 0xF];
    *p++ = (char)('0' + dlc);
    const unsigned char *d = (const unsigned char *)view.buf;
    for (int i = 0; i < dlc; i++) {
        *p++ = HEX[d[i] >> 4];
        *p++ = HEX[d[i] & 0xF];
    }
    *p = '\r';
    PyBuffer_Release(&view);
    return PyLong_FromSsize_t(m);
}


/* put_torques(out, n, ids, taus) -> end, -1 if out is too short, -2 if a torque does not
 * fit a float32: the cycle's ODrive Set_Input_Torque lines ("t" + id + "8" + the float32
 * little-endian, four zero bytes, CR; a non-finite torque as 0, as OdriveProfile.write)
 * into the bytearray out at n, in the order of ids, in one call. */
static PyObject *put_torques(PyObject *self, PyObject *args)
{
    PyObject *out, *ids, *taus;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "O!nO!O!", &PyByteArray_Type, &out, &n, &PyTuple_Type, &ids, &PyList_Type, &taus))
        return NULL;
    Py_ssize_t m = PyTuple_GET_SIZE(ids);
    if (PyList_GET_SIZE(taus) != m) {
        PyErr_SetString(PyExc_ValueError, "put_torques: as many torques as ids expected");
        return NULL;
    }
    if (n < 0 || m > (PY_SSIZE_T_MAX - n) / 22 || n + 22 * m > PyByteArray_GET_SIZE(out))
        return PyLong_FromLong(-1);
    unsigned char payload[8 * 64];
    unsigned long cids[64];
    if (m > 64) {
        PyErr_SetString(PyExc_ValueError, "put_torques: at most 64 axes");
        return NULL;
    }
    for (Py_ssize_t a = 0; a < m; a++) {         /* every value first: nothing written on a refusal */
        unsigned long cid = PyLong_AsUnsignedLong(PyTuple_GET_ITEM(ids, a));
        if (cid == (unsigned long)-1 && PyErr_Occurred()) return NULL;
        if (cid > 0x7FF) { PyErr_SetString(PyExc_ValueError, "put_torques: not an 11-bit id"); return NULL; }
        double t = PyFloat_AsDouble(PyList_GET_ITEM(taus, a));
        if (t == -1.0 && PyErr_Occurred()) return NULL;
        if (!isfinite(t)) t = 0.0;
        float f = (float)t;
        if (isinf(f)) return PyLong_FromLong(-2);  /* struct.pack("<f") raises: the reference's */
        uint32_t u;
        memcpy(&u, &f, 4);
        unsigned char *b = payload + 8 * a;
        b[0] = u & 0xFF; b[1] = (u >> 8) & 0xFF; b[2] = (u >> 16) & 0xFF; b[3] = u >> 24;
        b[4] = b[5] = b[6] = b[7] = 0;
        cids[a] = cid;
    }
    char *p = PyByteArray_AS_STRING(out) + n;
    for (Py_ssize_t a = 0; a < m; a++) {
        *p++ = 't';
        for (int i = 2; i >= 0; i--)
            *p++ = HEX[(cids[a] >> (4 * i)) & 0xF];
        *p++ = '8';
        for (int i = 0; i < 8; i++) {
            *p++ = HEX[payload[8 * a + i] >> 4];
            *p++ = HEX[payload[8 * a + i] & 0xF];
        }
        *p++ = '\r';
    }
    return PyLong_FromSsize_t(n + 22 * m);
}

/* le_decode's fields of the first length bytes of d into the dict out; -1 with an error set. */
static int le_fields(const unsigned char *d, Py_ssize_t length, PyObject *fields, PyObject *out)
{
    uint64_t raw = 0;
    for (Py_ssize_t i = length - 1; i >= 0; i--)
        raw = raw << 8 | d[i];
    Py_ssize_t nf = PyTuple_GET_SIZE(fields);
    for (Py_ssize_t f = 0; f < nf; f++) {
        PyObject *spec = PyTuple_GET_ITEM(fields, f);
        PyObject *name, *scale, *offset, *convert;
        unsigned long long shift, mask, sign, span;
        int kind;
        if (!PyArg_ParseTuple(spec, "OKKKKiOOO", &name, &shift, &mask, &sign, &span, &kind, &scale, &offset, &convert))
            return -1;
        if (shift > 63) {
            PyErr_SetString(PyExc_ValueError, "le_decode: shift beyond 63");
            return -1;
        }
        uint64_t u = (raw >> shift) & mask;
        int64_t v = (int64_t)u;
        if (u & sign)
            v = (int64_t)(u - span);       /* two's complement of a field narrower than 64 bits */
        PyObject *val;
        if (kind == 1 && PyFloat_CheckExact(scale) && PyFloat_CheckExact(offset)) {
            val = PyFloat_FromDouble((double)v * PyFloat_AS_DOUBLE(scale) + PyFloat_AS_DOUBLE(offset));
        } else {
            PyObject *iv = PyLong_FromLongLong(v);
            if (iv == NULL) return -1;
            if (kind == 0) {
                val = iv;
            } else if (kind == 1) {
                PyObject *t = PyNumber_Multiply(iv, scale);
                Py_DECREF(iv);
                val = t ? PyNumber_Add(t, offset) : NULL;
                Py_XDECREF(t);
            } else {
                val = PyObject_CallFunctionObjArgs(convert, iv, Py_False, NULL);
                Py_DECREF(iv);
            }
        }
        if (val == NULL) return -1;
        int rc = PyDict_SetItem(out, name, val);
        Py_DECREF(val);
        if (rc < 0) return -1;
    }
    return 0;
}

static PyObject *le_decode(PyObject *self, PyObject *args)
{
    PyObject *data, *fields, *out;
    Py_ssize_t length;
    if (!PyArg_ParseTuple(args, "OnO!O!", &data, &length, &PyTuple_Type, &fields, &PyDict_Type, &out))
        return NULL;
    if (length < 0 || length > 8) {
        PyErr_SetString(PyExc_ValueError, "le_decode: message length beyond 8 bytes");
        return NULL;
    }
    Py_buffer view;
    if (PyObject_GetBuffer(data, &view, PyBUF_SIMPLE) < 0)
        return NULL;
    if (view.len < length) {
        PyBuffer_Release(&view);
        Py_RETURN_NONE;
    }
    unsigned char d[8];
    memcpy(d, view.buf, (size_t)length);
    PyBuffer_Release(&view);
    if (le_fields(d, length, fields, out) < 0)
        return NULL;
    Py_INCREF(out);
    return out;
}

static PyObject *health(PyObject *self, PyObject *args)
{
    PyObject *d, *i, *p, *plan, *high, *valid, *age, *out;
    double now, frozen, h, warn;
    int active;
    if (!PyArg_ParseTuple(args, "OOOO!dpdddO!O!OO", &d, &i, &p, &PyTuple_Type, &plan, &now, &active, &frozen,
                          &h, &warn, &PyList_Type, &high, &PyList_Type, &valid, &age, &out))
        return NULL;
    Fast f;
    memset(&f, 0, sizeof f);
    Py_buffer ages, outv;
    memset(&ages, 0, sizeof ages);
    memset(&outv, 0, sizeof outv);
    PyObject *result = NULL;
    if (block_views(d, i, p, &f) < 0
        || PyObject_GetBuffer(age, &ages, PyBUF_FORMAT | PyBUF_WRITABLE) < 0
        || PyObject_GetBuffer(out, &outv, PyBUF_FORMAT | PyBUF_WRITABLE) < 0)
        goto done;
    if (ages.itemsize != 8 || strcmp(ages.format, "d") || outv.itemsize != 8 || strcmp(outv.format, "d")
        || outv.len < 8) {
        PyErr_SetString(PyExc_TypeError, "health: age and out must be arrays of 'd'");
        goto done;
    }
    double *agev = (double *)ages.buf, max_age = 0.0;
    Py_ssize_t naxes = ages.len / 8;
    unsigned long long mask = 0;
    for (Py_ssize_t e = 0; e < PyTuple_GET_SIZE(plan); e++) {
        PyObject *entry = PyTuple_GET_ITEM(plan, e), *cond;
        Py_ssize_t ax, k;
        if (!PyArg_ParseTuple(entry, "nnO", &ax, &k, &cond))
            goto done;
        if (ax < 0 || ax >= 64 || ax >= naxes || ax >= PyList_GET_SIZE(valid) || ax >= PyList_GET_SIZE(high)
            || k < 0 || k >= f.slots) {
            PyErr_SetString(PyExc_IndexError, "health: an axis or slot out of range");
            goto done;
        }
        double *dv = f.dd + k * ND, *pv = f.pp + k * NP;
        long long *iv = f.ii + k * NI;
        double a = now - dv[D_POS_TIME];
        int fresh = a <= pv[P_FB_TIMEOUT];
        PyObject *ok = fresh && !iv[I_JUMP] && !iv[I_REJ] ? Py_True : Py_False;
        Py_INCREF(ok);
        PyList_SetItem(valid, ax, ok);                /* steals ok, drops the old bool */
        iv[I_JUMP] = 0;
        iv[I_REJ] = 0;
        agev[ax] = a;
        if (a > max_age && iv[I_FB_COUNT])
            max_age = a;
        if (!active)
            continue;
        int attention = !fresh;
        if (!attention) {
            PyObject *hs = PyList_GET_ITEM(high, ax);
            if (!PyFloat_Check(hs)) {
                attention = 1;                         /* not a float: the Python checks decide */
            } else {
                double since = PyFloat_AS_DOUBLE(hs), pc = dv[D_PCT];
                attention = now - (since >= pc ? since : pc) > frozen
                    || now - dv[D_HB_TIME] > pv[P_HB_TIMEOUT]
                    || iv[I_HB_ERR] != 0 || iv[I_HB_STATE] != AXIS_STATE_CLOSED_LOOP;
            }
        }
        if (!attention) {
            PyObject *sc = PyObject_GetAttr(cond, s_saturated_cycles);
            if (sc == NULL) goto done;
            long long cycles = PyLong_Check(sc) ? PyLong_AsLongLong(sc) : -1;
            Py_DECREF(sc);
            if (cycles == -1 && PyErr_Occurred()) PyErr_Clear();
            attention = cycles < 0 || (double)cycles * h > warn;
        }
        if (attention)
            mask |= 1ULL << ax;
    }
    ((double *)outv.buf)[0] = max_age;
    result = PyLong_FromUnsignedLongLong(mask);
done:
    fast_release(&f);
    if (ages.obj) PyBuffer_Release(&ages);
    if (outv.obj) PyBuffer_Release(&outv);
    return result;
}


/* pull(out, plan, d, age, row): GatewaySlave.bind's pull of the gateway's outputs into
 * the master's float64 buffer out, from a plan of (k, kind, obj, index, start):
 *   0 the block's doubles d[index] (an axis' q), start where not finite
 *   1 obj.get(index, start) (a signal reader's values)      2 start (held)
 *   3 float(obj[index]) (a gateway list: tau_applied, saturated, valid)
 *   4 age[index], -1 where not finite                       5 float(obj.mode)
 *   6 row[index] (the rig's ground truth, one snapshot per cycle)
 *   7 obj.q (an axis state outside the block), start where not finite
 * each value as numpy stores the Python one (a double; True 1.0). */
static PyObject *pull(PyObject *self, PyObject *args)
{
    PyObject *out, *plan, *d, *age, *row;
    if (!PyArg_ParseTuple(args, "OO!OOO", &out, &PyTuple_Type, &plan, &d, &age, &row))
        return NULL;
    Py_buffer ov, dv, av;
    memset(&ov, 0, sizeof ov); memset(&dv, 0, sizeof dv); memset(&av, 0, sizeof av);
    PyObject *result = NULL;
    if (PyObject_GetBuffer(out, &ov, PyBUF_FORMAT | PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) < 0
        || PyObject_GetBuffer(d, &dv, PyBUF_FORMAT) < 0 || PyObject_GetBuffer(age, &av, PyBUF_FORMAT) < 0)
        goto done;
    if (ov.itemsize != 8 || strcmp(ov.format, "d") || dv.itemsize != 8 || strcmp(dv.format, "d")
        || av.itemsize != 8 || strcmp(av.format, "d")) {
        PyErr_SetString(PyExc_TypeError, "pull: out, d and age must be float64 buffers");
        goto done;
    }
    double *o = (double *)ov.buf;
    const double *dd = (const double *)dv.buf, *aa = (const double *)av.buf;
    Py_ssize_t no = ov.len / 8, nd = dv.len / 8, na = av.len / 8;
    for (Py_ssize_t e = 0; e < PyTuple_GET_SIZE(plan); e++) {
        PyObject *entry = PyTuple_GET_ITEM(plan, e), *obj, *index;
        Py_ssize_t k;
        int kind;
        double start, v;
        if (!PyTuple_Check(entry) || !PyArg_ParseTuple(entry, "niOOd", &k, &kind, &obj, &index, &start)) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "pull: a plan entry is not a tuple");
            goto done;
        }
        if (k < 0 || k >= no) { PyErr_SetString(PyExc_IndexError, "pull: output index out of range"); goto done; }
        Py_ssize_t j = 0;
        if (kind == 0 || kind == 3 || kind == 4 || kind == 6) {
            j = PyLong_AsSsize_t(index);
            if (j == -1 && PyErr_Occurred()) goto done;
        }
        if (kind == 0) {
            if (j < 0 || j >= nd) { PyErr_SetString(PyExc_IndexError, "pull: block index out of range"); goto done; }
            v = isfinite(dd[j]) ? dd[j] : start;
        } else if (kind == 1) {
            if (!PyDict_Check(obj)) { PyErr_SetString(PyExc_TypeError, "pull: kind 1 needs a dict"); goto done; }
            PyObject *x = PyDict_GetItemWithError(obj, index);          /* borrowed */
            if (x == NULL) {
                if (PyErr_Occurred()) goto done;
                v = start;
            } else {
                v = PyFloat_AsDouble(x);
                if (v == -1.0 && PyErr_Occurred()) goto done;
            }
        } else if (kind == 2) {
            v = start;
        } else if (kind == 3) {
            if (!PyList_Check(obj) || j < 0 || j >= PyList_GET_SIZE(obj)) {
                PyErr_SetString(PyExc_IndexError, "pull: list index out of range"); goto done;
            }
            v = PyFloat_AsDouble(PyList_GET_ITEM(obj, j));
            if (v == -1.0 && PyErr_Occurred()) goto done;
        } else if (kind == 4) {
            if (j < 0 || j >= na) { PyErr_SetString(PyExc_IndexError, "pull: age index out of range"); goto done; }
            v = isfinite(aa[j]) ? aa[j] : -1.0;
        } else if (kind == 6) {
            if (!PyTuple_Check(row) || j < 0 || j >= PyTuple_GET_SIZE(row)) {
                PyErr_SetString(PyExc_IndexError, "pull: ground-truth index out of range"); goto done;
            }
            v = PyFloat_AsDouble(PyTuple_GET_ITEM(row, j));
            if (v == -1.0 && PyErr_Occurred()) goto done;
        } else if (kind == 5 || kind == 7) {
            PyObject *x = PyObject_GetAttr(obj, kind == 5 ? s_mode : s_q);
            if (x == NULL) goto done;
            v = PyFloat_AsDouble(x);
            Py_DECREF(x);
            if (v == -1.0 && PyErr_Occurred()) goto done;
            if (kind == 7 && !isfinite(v)) v = start;
        } else {
            PyErr_Format(PyExc_ValueError, "pull: unknown kind %d", kind);
            goto done;
        }
        o[k] = v;
    }
    result = Py_None;
    Py_INCREF(result);
done:
    if (ov.obj) PyBuffer_Release(&ov);
    if (dv.obj) PyBuffer_Release(&dv);
    if (av.obj) PyBuffer_Release(&av);
    return result;
}


/* feed(fast, msg, now) -> True if taken: one received can.Message (a transport
 * without the bulk receive, e.g. socketcan) through dispatch's fast path; False: its
 * Python handler's, as in dispatch (an extended or unknown id, a frame left as it is). */
static PyObject *feed(PyObject *self, PyObject *args)
{
    PyObject *fastobj, *msg, *now;
    if (!PyArg_ParseTuple(args, "OOO", &fastobj, &msg, &now))
        return NULL;
    double tnow = PyFloat_AsDouble(now);
    if (tnow == -1.0 && PyErr_Occurred())
        return NULL;
    PyObject *idobj = PyObject_GetAttr(msg, s_arbitration_id);
    if (idobj == NULL) return NULL;
    unsigned long cid = PyLong_AsUnsignedLong(idobj);
    Py_DECREF(idobj);
    if (cid == (unsigned long)-1 && PyErr_Occurred()) { PyErr_Clear(); Py_RETURN_FALSE; }
    if (cid >= FAST_IDS) Py_RETURN_FALSE;
    Fast fast;
    memset(&fast, 0, sizeof fast);
    PyObject *result = NULL;
    if (fast_open(fastobj, &fast) < 0) goto done;
    if (fast.id[cid] < 0) { result = Py_False; Py_INCREF(result); goto done; }
    PyObject *rem = PyObject_GetAttr(msg, s_is_remote_frame);
    if (rem == NULL) goto done;
    int remote = PyObject_IsTrue(rem);
    Py_DECREF(rem);
    if (remote < 0) goto done;
    PyObject *data = PyObject_GetAttr(msg, s_data);
    if (data == NULL) goto done;
    Py_buffer view;
    if (PyObject_GetBuffer(data, &view, PyBUF_SIMPLE) < 0) { Py_DECREF(data); goto done; }
    unsigned char bytes[8];
    /* the handlers read len(msg.data): a frame of more than 8 bytes (CAN FD) is theirs */
    int dlc = view.len > 8 ? -1 : (int)view.len;
    if (dlc > 0) memcpy(bytes, view.buf, (size_t)dlc);
    PyBuffer_Release(&view);
    Py_DECREF(data);
    int taken = dlc < 0 ? 0 : fast_frame(&fast, fast.id[cid], remote, dlc, bytes, tnow, now);
    if (taken < 0) goto done;
    result = taken ? Py_True : Py_False;
    Py_INCREF(result);
done:
    fast_release(&fast);
    return result;
}

static PyMethodDef methods[] = {
    {"dispatch", dispatch, METH_VARARGS, "Parse the complete SLCAN lines of a bytearray and hand each frame to its handler."},
    {"put_frame", put_frame, METH_VARARGS, "Format one SLCAN data-frame line into a preallocated bytearray."},
    {"health", health, METH_VARARGS, "The gateway's per-axis health over a feedback block; the axes to check in Python."},
    {"feed", feed, METH_VARARGS, "One received can.Message through dispatch's fast path; True if taken."},
    {"pull", pull, METH_VARARGS, "The gateway slave's outputs into the master's float64 buffer, from a plan."},
    {"put_torques", put_torques, METH_VARARGS, "The cycle's ODrive torque lines into a preallocated bytearray."},
    {"le_decode", le_decode, METH_VARARGS, "Decode little-endian integer signals into a dict."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_slcan", NULL, -1, methods};

PyMODINIT_FUNC PyInit__slcan(void)
{
    if (!(s_arbitration_id = PyUnicode_InternFromString("arbitration_id"))
        || !(s_is_extended_id = PyUnicode_InternFromString("is_extended_id"))
        || !(s_is_remote_frame = PyUnicode_InternFromString("is_remote_frame"))
        || !(s_dlc = PyUnicode_InternFromString("dlc"))
        || !(s_data = PyUnicode_InternFromString("data"))
        || !(s_drive_status = PyUnicode_InternFromString("drive_status"))
        || !(s_saturated_cycles = PyUnicode_InternFromString("saturated_cycles"))
        || !(s_mode = PyUnicode_InternFromString("mode"))
        || !(s_q = PyUnicode_InternFromString("q"))
        || !(s_counter = PyUnicode_InternFromString("_counter"))
        || !(s_time = PyUnicode_InternFromString("time")))
        return NULL;
    return PyModule_Create(&module);
}
