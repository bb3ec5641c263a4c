//! One field list per per-drone constant struct: `constant_struct!` declares the `#[repr(C)]` struct (generic over the scalar `R`, default `f32`) and
//! derives from the same list both the lane gather the CPU backend uses and the
//! `FIELDS` table (name, byte offset, byte size) that the WGSL layout tests compare with
//! the shader's struct.

use super::{LaneIndex, Lanes};

/// A field type of a per-drone constant struct (`f32`, `[f32; K]`, `[[f32; K]; M]`) and
/// its counterpart over lanes.
pub trait LaneField {
    /// The field over [`Lanes`] of `W` lanes.
    type Lanes<const W: usize>;
    /// Gathers the field of the drones `idx` names, `read` picking it from an element.
    fn gather_field<S, const W: usize>(idx: &LaneIndex<W>, src: &[S], read: impl Fn(&S) -> &Self) -> Self::Lanes<W>;
}

impl LaneField for f32 {
    type Lanes<const W: usize> = Lanes<W>;
    #[inline(always)]
    fn gather_field<S, const W: usize>(idx: &LaneIndex<W>, src: &[S], read: impl Fn(&S) -> &f32) -> Lanes<W> {
        idx.gather(src, |s| *read(s))
    }
}

impl<const K: usize> LaneField for [f32; K] {
    type Lanes<const W: usize> = [Lanes<W>; K];
    #[inline(always)]
    fn gather_field<S, const W: usize>(idx: &LaneIndex<W>, src: &[S], read: impl Fn(&S) -> &[f32; K]) -> [Lanes<W>; K] {
        super::array_fn(Lanes([0.0; W]), |k| idx.gather(src, |s| read(s)[k]))
    }
}

impl<const K: usize, const M: usize> LaneField for [[f32; K]; M] {
    type Lanes<const W: usize> = [[Lanes<W>; K]; M];
    #[inline(always)]
    fn gather_field<S, const W: usize>(
        idx: &LaneIndex<W>,
        src: &[S],
        read: impl Fn(&S) -> &[[f32; K]; M],
    ) -> [[Lanes<W>; K]; M] {
        super::array_fn([Lanes([0.0; W]); K], |i| {
            super::array_fn(Lanes([0.0; W]), |j| idx.gather(src, |s| read(s)[i][j]))
        })
    }
}

/// Declares a per-drone constant struct `Name<R = f32>` (fields `R`, `[R; K]` or
/// `[[R; K]; M]`) and, from its one field list, `Name::<Lanes<W>>::gather` (the fields of
/// the drones a [`LaneIndex`] names) and `Name::<f32>::FIELDS` (every field's name,
/// byte offset and byte size, in order: what the WGSL twin's members must be).
macro_rules! constant_struct {
    ($(#[$m:meta])* pub struct $name:ident<R = f32> { $( $(#[$fm:meta])* pub $f:ident : $t:ty ),* $(,)? }) => {
        $(#[$m])*
        pub struct $name<R = f32> {
            $( $(#[$fm])* pub $f: $t, )*
        }

        impl<const W: usize> $name<$crate::math::Lanes<W>> {
            /// Gathers the values of the drones `idx` names (one per lane; a broadcast
            /// when the array holds one shared value).
            #[inline(always)]
            pub fn gather(src: &[$name<f32>], idx: &$crate::math::LaneIndex<W>) -> Self {
                $name { $( $f: $crate::math::LaneField::gather_field(idx, src, |m: &$name<f32>| &m.$f), )* }
            }
        }

        impl $name<f32> {
            /// Every field as `(name, byte offset, byte size)`, in declaration order (the
            /// layout of the WGSL twin).
            pub const FIELDS: &'static [(&'static str, usize, usize)] = &[
                $( (stringify!($f), std::mem::offset_of!($name<f32>, $f), { type R = f32; std::mem::size_of::<$t>() }), )*
            ];
        }
    };
}
pub(crate) use constant_struct;
