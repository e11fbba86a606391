//! The mode shapes of several magnets at once (issue 16): the Chebyshev recurrence of
//! [`super::sines`] for up to [`LANES`] angles interleaved, so their serial chains (a multiply
//! and a subtraction per mode) overlap instead of running one after the other. Each lane does
//! exactly the operations of [`super::sines`] in the same order: the same numbers bit for bit.

/// Magnets processed together.
pub const LANES: usize = 4;

/// `out[rows[l]·modes + n − 1] = sin(n θ_l)`, n = 1..=modes, for the first `count` lanes.
pub fn sines_rows(
    theta: &[f64; LANES],
    rows: &[usize; LANES],
    count: usize,
    modes: usize,
    out: &mut [f64],
) {
    let count = count.min(LANES);
    if count == 0 {
        return;
    }
    let (mut two_c, mut prev, mut cur) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let mut row = [&mut [][..], &mut [][..], &mut [][..], &mut [][..]];
    let mut rest = out;
    let mut taken = 0;
    // the rows in ascending order (the magnets are visited in order)
    for l in 0..count {
        let (s1, c1) = theta[l].sin_cos();
        two_c[l] = 2.0 * c1;
        cur[l] = s1;
        let start = rows[l] * modes;
        if start < taken || rest.len() < start - taken + modes {
            return;
        }
        let (_, tail) = rest.split_at_mut(start - taken);
        let (r, tail) = tail.split_at_mut(modes);
        row[l] = r;
        rest = tail;
        taken = start + modes;
    }
    if count == LANES {
        for n in 0..modes {
            for l in 0..LANES {
                row[l][n] = cur[l];
                let next = two_c[l] * cur[l] - prev[l];
                prev[l] = cur[l];
                cur[l] = next;
            }
        }
    } else {
        for n in 0..modes {
            for l in 0..count {
                row[l][n] = cur[l];
                let next = two_c[l] * cur[l] - prev[l];
                prev[l] = cur[l];
                cur[l] = next;
            }
        }
    }
}
