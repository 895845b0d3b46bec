//! A large modal pass split over threads gives the same numbers to the last
//! bit as on one thread: the chunks and the order their sums are added in do
//! not depend on the thread count (`scheme::parallel`).

use super::common::*;

#[test]
fn results_do_not_depend_on_the_thread_count() {
    // 512 x 512 counts at the centre, no folding: the 65,536 odd-odd modes,
    // the smallest set that is split
    for method in ["\"iterative\"", "\"splitting4\""] {
        let base = edit(
            &reference_toml(),
            &[
                ("", "t_end", "3.0"),
                ("chains", "granules", "2"),
                ("boundary", "modes", "[512, 512]"),
                ("boundary", "merge_degenerate", "false"),
                ("solver", "method", method),
                ("output", "every", "1"),
            ],
        );
        let one = run(&edit(&base, &[("solver", "threads", "1")]));
        let two = run(&edit(&base, &[("solver", "threads", "2")]));
        assert_eq!(one.stat("modes"), 65_536.0);
        for (table, column) in [
            ("interface", "force"),
            ("interface", "w_contact"),
            ("interface", "w_velocity"),
            ("energy", "boundary"),
        ] {
            let (a, b) = (col(&one, table, column), col(&two, table, column));
            assert!(a.iter().any(|x| *x != 0.0), "{table}.{column} never moves");
            assert!(
                a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{method}: {table}.{column} differs between 1 and 2 threads"
            );
        }
    }
}
