"""Vector operations on rows of :data:`LANES` values, for the lanes kernel (:mod:`models.batch`).

Each function reads or writes one row of ``LANES`` consecutive float64 values of a flat array
(a row starts at an offset, in values) as one LLVM vector: the compiler's own vectoriser leaves
the lanes kernel's loops scalar, as it cannot prove that the kernel's work arrays do not
overlap. The arithmetic is the scalar code's, lane by lane, in the same order (separate
multiplies and adds, never fused: IEEE results equal to the bit), so a lane computes what
:func:`models.multibody.integrate` computes for its run.

No bounds checks (as numba's default for array indexing): the offsets come from the
compiled system's index arrays.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

LANES = 8
"""Runs in one lane row (a compile-time constant of the vector type)."""

_F64 = ir.DoubleType()
_VT = ir.VectorType(_F64, LANES)


def _ptr(context, builder, aryty, ary, off):
    data = context.make_array(aryty)(context, builder, ary).data
    return builder.bitcast(builder.gep(data, [off]), _VT.as_pointer())


def _load(context, builder, aryty, ary, off):
    return builder.load(_ptr(context, builder, aryty, ary, off), align=8)


def _store(context, builder, aryty, ary, off, value):
    builder.store(value, _ptr(context, builder, aryty, ary, off), align=8)


def _splat(builder, c):
    v = ir.Constant(_VT, ir.Undefined)
    v = builder.insert_element(v, c, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(ir.IntType(32), LANES),
                                                    [0] * LANES))


def _f64(context, builder, ty, value):
    return context.cast(builder, value, ty, types.float64)


def _i64(context, builder, ty, value):
    return context.cast(builder, value, ty, types.int64)


@intrinsic
def vdot3(typingctx, out, oo, x, o0, o1, o2, c0, c1, c2):
    """``out[oo:+L] = ((0.0 + c0 x[o0:+L]) + c1 x[o1:+L]) + c2 x[o2:+L]``."""
    sig = types.void(out, oo, x, o0, o1, o2, c0, c1, c2)

    def codegen(context, builder, signature, args):
        t = signature.args
        off = [_i64(context, builder, t[k], args[k]) for k in (1, 3, 4, 5)]
        cs = [_splat(builder, _f64(context, builder, t[k], args[k])) for k in (6, 7, 8)]
        acc = ir.Constant(_VT, [0.0] * LANES)
        for c, o in zip(cs, off[1:]):
            acc = builder.fadd(acc, builder.fmul(c, _load(context, builder, t[2], args[2], o)))
        _store(context, builder, t[0], args[0], off[0], acc)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vcopy(typingctx, out, oo, x, ox):
    """``out[oo:+L] = x[ox:+L]``."""
    sig = types.void(out, oo, x, ox)

    def codegen(context, builder, signature, args):
        t = signature.args
        v = _load(context, builder, t[2], args[2], _i64(context, builder, t[3], args[3]))
        _store(context, builder, t[0], args[0], _i64(context, builder, t[1], args[1]), v)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vfill(typingctx, out, oo, c):
    """``out[oo:+L] = c``."""
    sig = types.void(out, oo, c)

    def codegen(context, builder, signature, args):
        t = signature.args
        v = _splat(builder, _f64(context, builder, t[2], args[2]))
        _store(context, builder, t[0], args[0], _i64(context, builder, t[1], args[1]), v)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vaxpy(typingctx, y, oy, c, x, ox):
    """``y[oy:+L] = y[oy:+L] + c x[ox:+L]``."""
    sig = types.void(y, oy, c, x, ox)

    def codegen(context, builder, signature, args):
        t = signature.args
        o_y = _i64(context, builder, t[1], args[1])
        v = builder.fmul(_splat(builder, _f64(context, builder, t[2], args[2])),
                         _load(context, builder, t[3], args[3],
                               _i64(context, builder, t[4], args[4])))
        _store(context, builder, t[0], args[0], o_y,
               builder.fadd(_load(context, builder, t[0], args[0], o_y), v))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vadd(typingctx, y, oy, x, ox):
    """``y[oy:+L] = y[oy:+L] + x[ox:+L]``."""
    sig = types.void(y, oy, x, ox)

    def codegen(context, builder, signature, args):
        t = signature.args
        o_y = _i64(context, builder, t[1], args[1])
        v = _load(context, builder, t[2], args[2], _i64(context, builder, t[3], args[3]))
        _store(context, builder, t[0], args[0], o_y,
               builder.fadd(_load(context, builder, t[0], args[0], o_y), v))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vadds(typingctx, y, oy, c):
    """``y[oy:+L] = y[oy:+L] + c``."""
    sig = types.void(y, oy, c)

    def codegen(context, builder, signature, args):
        t = signature.args
        o_y = _i64(context, builder, t[1], args[1])
        _store(context, builder, t[0], args[0], o_y,
               builder.fadd(_load(context, builder, t[0], args[0], o_y),
                            _splat(builder, _f64(context, builder, t[2], args[2]))))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vscale(typingctx, out, oo, x, ox, c):
    """``out[oo:+L] = x[ox:+L] c``."""
    sig = types.void(out, oo, x, ox, c)

    def codegen(context, builder, signature, args):
        t = signature.args
        v = builder.fmul(_load(context, builder, t[2], args[2],
                               _i64(context, builder, t[3], args[3])),
                         _splat(builder, _f64(context, builder, t[4], args[4])))
        _store(context, builder, t[0], args[0], _i64(context, builder, t[1], args[1]), v)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vlin2(typingctx, out, oo, a, x, ox, b, y, oy):
    """``out[oo:+L] = a x[ox:+L] - b y[oy:+L]``."""
    sig = types.void(out, oo, a, x, ox, b, y, oy)

    def codegen(context, builder, signature, args):
        t = signature.args
        ax = builder.fmul(_splat(builder, _f64(context, builder, t[2], args[2])),
                          _load(context, builder, t[3], args[3],
                                _i64(context, builder, t[4], args[4])))
        by = builder.fmul(_splat(builder, _f64(context, builder, t[5], args[5])),
                          _load(context, builder, t[6], args[6],
                                _i64(context, builder, t[7], args[7])))
        _store(context, builder, t[0], args[0], _i64(context, builder, t[1], args[1]),
               builder.fsub(ax, by))
        return context.get_dummy_value()

    return sig, codegen


def _pair_force(context, builder, t, args, damping):
    """The codegen of a force element between points ``ia`` (``args[3]``) and ``ib``
    (``args[4]``) of rows ``fp``, ``pz``, ``pv`` (``args[0:3]``), stiffness ``args[5]``:
    ``f = k (pz[ia] - pz[ib]) + damping (pv[ia] - pv[ib])``, ``fp[ia] -= f``, ``fp[ib] += f``
    (in that order); ``damping`` a vector."""
    o_a = _i64(context, builder, t[3], args[3])
    o_b = _i64(context, builder, t[4], args[4])
    dz = builder.fsub(_load(context, builder, t[1], args[1], o_a),
                      _load(context, builder, t[1], args[1], o_b))
    dv = builder.fsub(_load(context, builder, t[2], args[2], o_a),
                      _load(context, builder, t[2], args[2], o_b))
    f = builder.fadd(builder.fmul(_splat(builder, _f64(context, builder, t[5], args[5])), dz),
                     builder.fmul(damping, dv))
    _store(context, builder, t[0], args[0], o_a,
           builder.fsub(_load(context, builder, t[0], args[0], o_a), f))
    _store(context, builder, t[0], args[0], o_b,
           builder.fadd(_load(context, builder, t[0], args[0], o_b), f))
    return context.get_dummy_value()


@intrinsic
def vpair(typingctx, fp, pz, pv, ia, ib, k, cv, oc, c):
    """A force element between points ``ia`` and ``ib`` (offsets), every lane:
    ``f = k (pz[ia] - pz[ib]) + (cv[oc] + c) (pv[ia] - pv[ib])``, then ``fp[ia] -= f`` and
    ``fp[ib] += f`` (in that order). ``cv`` holds the damping in force, a row per damper
    (:func:`vspring` for a constant one)."""
    sig = types.void(fp, pz, pv, ia, ib, k, cv, oc, c)

    def codegen(context, builder, signature, args):
        t = signature.args
        cc = builder.fadd(_load(context, builder, t[6], args[6],
                                _i64(context, builder, t[7], args[7])),
                          _splat(builder, _f64(context, builder, t[8], args[8])))
        return _pair_force(context, builder, t, args, cc)

    return sig, codegen


@intrinsic
def vspring(typingctx, fp, pz, pv, ia, ib, k, c):
    """A spring-damper of constant ``c``: ``f = k (pz[ia] - pz[ib]) + c (pv[ia] - pv[ib])``,
    ``fp[ia] -= f``, ``fp[ib] += f``."""
    sig = types.void(fp, pz, pv, ia, ib, k, c)

    def codegen(context, builder, signature, args):
        t = signature.args
        return _pair_force(context, builder, t, args,
                           _splat(builder, _f64(context, builder, t[6], args[6])))

    return sig, codegen


@intrinsic
def vtyre(typingctx, fp, pz, ip, k, zr, w):
    """A tyre on point ``ip``: ``ft = k (zr - pz[ip])``, ``ft = w`` where ``ft < w`` (the
    lift-off clamp, ``w`` minus the static load), ``fp[ip] += ft``."""
    sig = types.void(fp, pz, ip, k, zr, w)

    def codegen(context, builder, signature, args):
        t = signature.args
        o = _i64(context, builder, t[2], args[2])
        wv = _splat(builder, _f64(context, builder, t[5], args[5]))
        ft = builder.fmul(_splat(builder, _f64(context, builder, t[3], args[3])),
                          builder.fsub(_splat(builder, _f64(context, builder, t[4], args[4])),
                                       _load(context, builder, t[1], args[1], o)))
        ft = builder.select(builder.fcmp_ordered("<", ft, wv), wv, ft)
        _store(context, builder, t[0], args[0], o,
               builder.fadd(_load(context, builder, t[0], args[0], o), ft))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vsel(typingctx, out, oo, x, ox, live):
    """``out[oo:+L] = x[ox:+L]`` in the lanes where ``live[:L]`` is not 0 (the others keep
    their values)."""
    sig = types.void(out, oo, x, ox, live)

    def codegen(context, builder, signature, args):
        t = signature.args
        o = _i64(context, builder, t[1], args[1])
        zero = ir.Constant(ir.IntType(64), 0)
        mask = builder.fcmp_unordered("!=", _load(context, builder, t[4], args[4], zero),
                                      ir.Constant(_VT, [0.0] * LANES))
        v = builder.select(mask, _load(context, builder, t[2], args[2],
                                       _i64(context, builder, t[3], args[3])),
                           _load(context, builder, t[0], args[0], o))
        _store(context, builder, t[0], args[0], o, v)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vab2(typingctx, qb, vb, kv, ka, vprev, aprev, du, o, dt, live):
    """One Adams-Bashforth 2 step of a coordinate's row (offset ``o``) in the lanes where
    ``live[:L]`` is not 0, as :func:`models.multibody.integrate` writes it: with ``v0 = vb``
    and ``a0 = kv[ka + o]``, ``qb += dt (1.5 v0 - 0.5 vprev)``,
    ``vb = v0 + dt (1.5 a0 - 0.5 aprev + 0.5 du)``, ``vprev = v0``, ``aprev = a0``."""
    sig = types.void(qb, vb, kv, ka, vprev, aprev, du, o, dt, live)

    def codegen(context, builder, signature, args):
        t = signature.args
        aq, av, ak, a_ka, avp, aap, adu, a_o, a_dt, alive = args
        o = _i64(context, builder, t[7], a_o)
        ko = builder.add(_i64(context, builder, t[3], a_ka), o)
        zero = ir.Constant(ir.IntType(64), 0)
        mask = builder.fcmp_unordered("!=", _load(context, builder, t[9], alive, zero),
                                      ir.Constant(_VT, [0.0] * LANES))
        dtv = _splat(builder, _f64(context, builder, t[8], a_dt))
        c15 = _splat(builder, ir.Constant(_F64, 1.5))
        c05 = _splat(builder, ir.Constant(_F64, 0.5))
        q = _load(context, builder, t[0], aq, o)
        v0 = _load(context, builder, t[1], av, o)
        a0 = _load(context, builder, t[2], ak, ko)
        vp = _load(context, builder, t[4], avp, o)
        ap = _load(context, builder, t[5], aap, o)
        d = _load(context, builder, t[6], adu, o)
        qn = builder.fadd(q, builder.fmul(dtv, builder.fsub(builder.fmul(c15, v0),
                                                            builder.fmul(c05, vp))))
        acc = builder.fadd(builder.fsub(builder.fmul(c15, a0), builder.fmul(c05, ap)),
                           builder.fmul(c05, d))
        vn = builder.fadd(v0, builder.fmul(dtv, acc))
        _store(context, builder, t[0], aq, o, builder.select(mask, qn, q))
        _store(context, builder, t[1], av, o, builder.select(mask, vn, v0))
        _store(context, builder, t[4], avp, o, builder.select(mask, v0, vp))
        _store(context, builder, t[5], aap, o, builder.select(mask, a0, ap))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vdf(typingctx, out, c1, o1, c0, o0, pv, ia, ib, live):
    """A damper's change of force per unit response, every lane: ``out[:L] = (c1[o1:+L] -
    c0[o0:+L]) (pv[ia:+L] - pv[ib:+L])`` where ``live[:L]`` is not 0, else 0."""
    sig = types.void(out, c1, o1, c0, o0, pv, ia, ib, live)

    def codegen(context, builder, signature, args):
        t = signature.args
        zero = ir.Constant(ir.IntType(64), 0)
        dc = builder.fsub(_load(context, builder, t[1], args[1],
                                _i64(context, builder, t[2], args[2])),
                          _load(context, builder, t[3], args[3],
                                _i64(context, builder, t[4], args[4])))
        dv = builder.fsub(_load(context, builder, t[5], args[5],
                                _i64(context, builder, t[6], args[6])),
                          _load(context, builder, t[5], args[5],
                                _i64(context, builder, t[7], args[7])))
        mask = builder.fcmp_unordered("!=", _load(context, builder, t[8], args[8], zero),
                                      ir.Constant(_VT, [0.0] * LANES))
        v = builder.select(mask, builder.fmul(dc, dv), ir.Constant(_VT, [0.0] * LANES))
        _store(context, builder, t[0], args[0], zero, v)
        return context.get_dummy_value()

    return sig, codegen


__all__ = ["LANES", "vab2", "vadd", "vadds", "vaxpy", "vcopy", "vdot3", "vfill", "vlin2",
           "vdf", "vpair", "vscale", "vsel", "vspring", "vtyre"]
