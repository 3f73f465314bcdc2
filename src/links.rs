//! The number of links N as one abstraction: the list of the sizes armlab is compiled for, and
//! the three ways code meets it.
//!
//! The list is written once, in `__supported_links!` below (`(2, L2) (3, L3)`); everything
//! else is generated from it:
//!
//! - [`SUPPORTED_LINKS`] (what a scenario's N is checked against) and [`MAX_LINKS`];
//! - [`crate::with_links!`]: a runtime N (a scenario's) as a `const N` in a generic body;
//! - [`ByLinks<F>`]: one value per supported N, `F::Of<N>` for a [`Family`] `F` (a
//!   controller's builds, `registry::ControllerSpec`), made by one generic [`Make`] and read
//!   back with [`ByLinks::get`]`::<N>`;
//! - [`OneOf<F>`]: one value of one N (an arm or a world of Python's, whose classes cannot be
//!   generic), with [`crate::on_links!`] running the same generic code on whichever it is.
//!
//! Adding a size is one more pair in that list (and the compile time and binary size of one
//! more instance of the generic stack).
//!
//! ```
//! use armlab::links::{ByLinks, Family, Make, OneOf};
//! /// The family of N-vectors of joint values.
//! struct Joints;
//! impl Family for Joints {
//!     type Of<const N: usize> = [f64; N];
//! }
//! /// Makes each size's member: N ones.
//! struct Ones;
//! impl Make<Joints> for Ones {
//!     fn make<const N: usize>(&mut self) -> [f64; N] {
//!         [1.0; N]
//!     }
//! }
//! let all = ByLinks::<Joints>::new(Ones);
//! assert_eq!(all.get::<3>(), Some(&[1.0; 3]));
//! assert_eq!(all.get::<9>(), None);
//!
//! fn sum<const N: usize>(q: &[f64; N]) -> f64 {
//!     q.iter().sum()
//! }
//! let one = OneOf::<Joints>::new::<3>([1.0, 2.0, 3.0]);
//! assert_eq!(armlab::on_links!(&one, |q| sum(q)), 6.0);
//! assert_eq!(one.links(), 3);
//! ```

use std::any::Any;

/// The supported numbers of links, each with the name of its variant of [`OneOf`] and its field
/// of [`ByLinks`]: the one list of them. It hands the list to the macro `$callback` (one of
/// this module's, exported so that `$crate::` reaches them from any crate).
#[doc(hidden)]
#[macro_export]
macro_rules! __supported_links {
    ($callback:ident { $($args:tt)* }) => {
        $crate::$callback! { [(2, L2) (3, L3)] $($args)* }
    };
}

/// Run `$body` with the const `$N` set to the runtime number of links `$n`, one of
/// [`SUPPORTED_LINKS`]: the one place where a scenario's N (known when its file is read) meets
/// the const-generic code below it (known when armlab is compiled). Its arms are generated
/// from the list of supported sizes ([`crate::links`]).
///
/// ```
/// let n = armlab::scenario::Scenario::paper().links();
/// let joints = armlab::with_links!(n, |N| armlab::arm::VecN::<N>::zeros().len());
/// assert_eq!(joints, 2);
/// ```
///
/// A number not in [`SUPPORTED_LINKS`] panics: a scenario's is checked when it loads.
#[macro_export]
macro_rules! with_links {
    ($n:expr, |$N:ident| $body:expr) => {
        $crate::__supported_links!(__with_links { $n, $N, $body })
    };
}

/// [`crate::with_links!`]'s `match`, one arm per supported size.
#[doc(hidden)]
#[macro_export]
macro_rules! __with_links {
    ([$(($k:literal, $V:ident))*] $n:expr, $N:ident, $body:expr) => {
        match $n {
            $($k => {
                #[allow(non_upper_case_globals, dead_code)]
                const $N: usize = $k;
                $body
            })*
            n => panic!(
                "{n} links: armlab is compiled for {:?} (a scenario's count is checked when it loads)",
                $crate::links::SUPPORTED_LINKS
            ),
        }
    };
}

/// `$body` with `$a` bound to the value inside a [`OneOf`] (or a reference to it, for `&one`
/// or `&mut one`), whichever its number of links: the body is compiled once per supported size.
#[macro_export]
macro_rules! on_links {
    ($one:expr, |$a:ident| $body:expr) => {
        $crate::__supported_links!(__on_links { $one, $a, $body })
    };
}

/// [`crate::on_links!`]'s `match`, one arm per supported size.
#[doc(hidden)]
#[macro_export]
macro_rules! __on_links {
    ([$(($k:literal, $V:ident))*] $one:expr, $a:ident, $body:expr) => {
        match $one {
            $($crate::links::OneOf::$V($a) => $body,)*
        }
    };
}

/// A family of types, one per number of links: `F::Of<N>` is its member for arms of N links
/// (`Arm<N>`, a controller's build for N links, …).
pub trait Family: 'static {
    /// The member for arms of N links.
    type Of<const N: usize>: 'static;
}

/// Makes a family's member for any N: what [`ByLinks::new`] calls once per supported size.
pub trait Make<F: Family> {
    /// The member for arms of N links.
    fn make<const N: usize>(&mut self) -> F::Of<N>;
}

/// Looks at a family's member for any N: what [`ByLinks::visit`] calls once per supported size.
pub trait Visit<F: Family> {
    /// Look at the member for arms of N links.
    fn visit<const N: usize>(&mut self, member: &F::Of<N>);
}

/// True when armlab is compiled for arms of `n` links.
pub const fn is_supported(n: usize) -> bool {
    let mut i = 0;
    while i < SUPPORTED_LINKS.len() {
        if SUPPORTED_LINKS[i] == n {
            return true;
        }
        i += 1;
    }
    false
}

/// The largest supported number of links (the size of a fixed array that holds any arm's
/// joint values).
pub const MAX_LINKS: usize = {
    let mut max = 0;
    let mut i = 0;
    while i < SUPPORTED_LINKS.len() {
        if SUPPORTED_LINKS[i] > max {
            max = SUPPORTED_LINKS[i];
        }
        i += 1;
    }
    max
};

// The paper's arm, and every two-link default of the library, must stay supported.
const _: () = assert!(is_supported(crate::scenario::LINKS));

// The identity casts: stable Rust cannot prove `F::Of<N>` the same type as `F::Of<2>` inside a
// `match N { 2 => … }`, so the arms generated below go through `Any`, which checks it. They are
// the one place in armlab where a value of a family changes its static type, each is called
// only in the arm where N equals the size it names (the types are then the same), and none can
// fail: the `expect`s below are unreachable.

/// `a` as the type `B`, which is `A`.
fn same_ref<A: 'static, B: 'static>(a: &A) -> &B {
    (a as &dyn Any)
        .downcast_ref()
        .expect("called only where A and B are one type")
}

/// `a` as the type `B`, which is `A`.
fn same_mut<A: 'static, B: 'static>(a: &mut A) -> &mut B {
    (a as &mut dyn Any)
        .downcast_mut()
        .expect("called only where A and B are one type")
}

/// `a` as the type `B`, which is `A` (moved, with no allocation).
fn same<A: 'static, B: 'static>(a: A) -> B {
    let mut a = Some(a);
    same_mut::<Option<A>, Option<B>>(&mut a)
        .take()
        .expect("just set")
}

/// The items made from the list of supported sizes.
#[doc(hidden)]
#[macro_export]
macro_rules! __links_items {
    ([$(($k:literal, $V:ident))*]) => {
        /// The numbers of links armlab is compiled for; [`crate::with_links!`] dispatches over
        /// them, and a scenario's must be one of them.
        pub const SUPPORTED_LINKS: [usize; [$($k),*].len()] = [$($k),*];

        /// One member of the family `F` per supported number of links: `F::Of<2>`,
        /// `F::Of<3>`, …
        #[allow(non_snake_case)]
        pub struct ByLinks<F: Family> {
            $(
                #[doc = concat!("The member for ", stringify!($k), " links.")]
                $V: F::Of<$k>,
            )*
        }

        impl<F: Family> ByLinks<F> {
            /// Each supported size's member, as `make` makes it.
            pub fn new(mut make: impl Make<F>) -> Self {
                Self {
                    $($V: make.make::<$k>(),)*
                }
            }

            /// The member for N links (`None` when armlab is not compiled for N).
            pub fn get<const N: usize>(&self) -> Option<&F::Of<N>> {
                match N {
                    $($k => Some(same_ref::<F::Of<$k>, F::Of<N>>(&self.$V)),)*
                    _ => None,
                }
            }

            /// The member for N links, to change (`None` when armlab is not compiled for N).
            pub fn get_mut<const N: usize>(&mut self) -> Option<&mut F::Of<N>> {
                match N {
                    $($k => Some(same_mut::<F::Of<$k>, F::Of<N>>(&mut self.$V)),)*
                    _ => None,
                }
            }

            /// Replace the member for N links (N must be supported: checked when compiled).
            pub fn set<const N: usize>(&mut self, member: F::Of<N>) {
                const { assert!(is_supported(N), "armlab is not compiled for this number of links") };
                match N {
                    $($k => self.$V = same::<F::Of<N>, F::Of<$k>>(member),)*
                    _ => {}
                }
            }

            /// Show every member to `v`, in increasing number of links.
            pub fn visit(&self, v: &mut impl Visit<F>) {
                $(v.visit::<$k>(&self.$V);)*
            }
        }

        impl<F: Family> Clone for ByLinks<F>
        where
            $(F::Of<$k>: Clone,)*
        {
            fn clone(&self) -> Self {
                Self {
                    $($V: self.$V.clone(),)*
                }
            }
        }

        impl<F: Family> Default for ByLinks<F>
        where
            $(F::Of<$k>: Default,)*
        {
            fn default() -> Self {
                Self {
                    $($V: Default::default(),)*
                }
            }
        }

        /// A member of the family `F` for one of the supported numbers of links (match it
        /// with [`crate::on_links!`]).
        pub enum OneOf<F: Family> {
            $(
                #[doc = concat!("An arm of ", stringify!($k), " links.")]
                $V(F::Of<$k>),
            )*
        }

        impl<F: Family> OneOf<F> {
            /// The member for N links (N must be supported: checked when compiled).
            pub fn new<const N: usize>(member: F::Of<N>) -> Self {
                const { assert!(is_supported(N), "armlab is not compiled for this number of links") };
                match N {
                    $($k => Self::$V(same::<F::Of<N>, F::Of<$k>>(member)),)*
                    _ => unreachable!("checked when compiled"),
                }
            }

            /// The member, if it is the one for N links.
            pub fn get<const N: usize>(&self) -> Option<&F::Of<N>> {
                match self {
                    $(Self::$V(m) if N == $k => Some(same_ref::<F::Of<$k>, F::Of<N>>(m)),)*
                    _ => None,
                }
            }

            /// Its number of links.
            pub fn links(&self) -> usize {
                match self {
                    $(Self::$V(_) => $k,)*
                }
            }
        }

        impl<F: Family> Clone for OneOf<F>
        where
            $(F::Of<$k>: Clone,)*
        {
            fn clone(&self) -> Self {
                match self {
                    $(Self::$V(m) => Self::$V(m.clone()),)*
                }
            }
        }
    };
}

crate::__supported_links!(__links_items {});

#[cfg(test)]
mod tests {
    use super::*;

    /// Joint-value arrays.
    struct Joints;
    impl Family for Joints {
        type Of<const N: usize> = [usize; N];
    }

    /// N copies of N.
    struct Ns;
    impl Make<Joints> for Ns {
        fn make<const N: usize>(&mut self) -> [usize; N] {
            [N; N]
        }
    }

    /// The sums of the members seen.
    struct Sums(Vec<usize>);
    impl Visit<Joints> for Sums {
        fn visit<const N: usize>(&mut self, member: &[usize; N]) {
            self.0.push(member.iter().sum());
        }
    }

    #[test]
    fn each_size_holds_its_own_member() {
        let mut all = ByLinks::<Joints>::new(Ns);
        for n in SUPPORTED_LINKS {
            let len = crate::with_links!(n, |N| all.get::<N>().map(|m| (m.len(), m[0])));
            assert_eq!(len, Some((n, n)));
        }
        assert_eq!(all.get::<1>(), None);
        assert_eq!(all.get_mut::<7>(), None);
        all.set::<2>([5, 6]);
        assert_eq!(all.get::<2>(), Some(&[5, 6]));
        *all.get_mut::<3>().unwrap() = [1, 1, 1];
        let mut sums = Sums(Vec::new());
        all.clone().visit(&mut sums);
        let mut want = vec![11, 3];
        want.extend(SUPPORTED_LINKS[2..].iter().map(|n| n * n));
        assert_eq!(sums.0, want);
    }

    #[test]
    fn one_of_knows_its_size() {
        let one = OneOf::<Joints>::new::<3>([1, 2, 3]);
        assert_eq!(one.links(), 3);
        assert_eq!(one.get::<3>(), Some(&[1, 2, 3]));
        assert_eq!(one.get::<2>(), None);
        let total: usize = crate::on_links!(&one.clone(), |q| q.iter().sum());
        assert_eq!(total, 6);
        let mut two = OneOf::<Joints>::new::<2>([4, 4]);
        crate::on_links!(&mut two, |q| q[0] = 1);
        assert_eq!(two.get::<2>(), Some(&[1, 4]));
    }

    #[test]
    fn the_list_is_sorted_and_starts_at_the_paper_arm() {
        assert_eq!(SUPPORTED_LINKS[0], crate::scenario::LINKS);
        assert!(SUPPORTED_LINKS.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(MAX_LINKS, SUPPORTED_LINKS[SUPPORTED_LINKS.len() - 1]);
        assert!(is_supported(3) && !is_supported(1));
    }
}
