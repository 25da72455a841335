// stats — summary statistics for results: import "stats" as stats;

/// Arithmetic mean of an array of numbers.
fn mean(xs) {
    if xs.len() == 0 { throw "stats::mean: the array is empty"; }
    let s = 0.0;
    for x in xs { s += x.to_float(); }
    s / xs.len().to_float()
}

/// Sample variance (divides by n - 1) of an array of numbers.
fn variance(xs) {
    if xs.len() < 2 { throw "stats::variance: needs at least 2 values"; }
    let m = mean(xs);
    let s = 0.0;
    for x in xs { let d = x.to_float() - m; s += d * d; }
    s / (xs.len() - 1).to_float()
}

/// Sample standard deviation of an array of numbers.
fn std(xs) { variance(xs).sqrt() }

/// Median of an array of numbers.
fn median(xs) {
    if xs.len() == 0 { throw "stats::median: the array is empty"; }
    let ys = [];
    for x in xs { ys.push(x.to_float()); }
    ys.sort();
    let n = ys.len();
    if n % 2 == 1 { ys[n / 2] } else { 0.5 * (ys[n / 2 - 1] + ys[n / 2]) }
}

/// Smallest and largest value as [min, max].
fn range(xs) {
    if xs.len() == 0 { throw "stats::range: the array is empty"; }
    let lo = xs[0].to_float();
    let hi = lo;
    for x in xs { let v = x.to_float(); if v < lo { lo = v; } if v > hi { hi = v; } }
    [lo, hi]
}

/// Standard error of the mean.
fn sem(xs) { std(xs) / xs.len().to_float().sqrt() }

/// A map with n, mean, std, min, max of an array of numbers.
fn summary(xs) {
    let r = range(xs);
    #{ n: xs.len(), mean: mean(xs), std: if xs.len() > 1 { std(xs) } else { 0.0 }, min: r[0], max: r[1] }
}
