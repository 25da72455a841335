//! Requests for memory, checked before they are made: a size whose product
//! overflows, or that needs more memory than the machine has, is refused with
//! the size it would need, and a buffer that cannot be had is an error rather
//! than the allocator's abort ("memory allocation of N bytes failed" ended
//! the process for `zeros(1e9)` under a memory limit, and `eye(4294967296)`'s
//! rows × cols wrapped around).

use crate::error::{Error, Result};

/// The machine's physical memory in bytes (16 GiB where it cannot be read).
pub fn physical_memory() -> u64 {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: sysconf only reads system configuration values.
        let (pages, page) = unsafe {
            (
                libc::sysconf(libc::_SC_PHYS_PAGES),
                libc::sysconf(libc::_SC_PAGESIZE),
            )
        };
        if pages > 0 && page > 0 {
            return pages as u64 * page as u64;
        }
    }
    16 << 30
}

/// What one request may take: the least of the physical memory, the memory
/// available now (`MemAvailable`: free plus reclaimable; a request beyond it
/// swaps or meets the OOM killer) and the process's address-space and data
/// limits (`ulimit -v`, `-d`), beyond which the allocator aborts.
pub fn request_limit() -> u64 {
    let mut limit = physical_memory();
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if let Ok(info) = std::fs::read_to_string("/proc/meminfo") {
            let available = info
                .lines()
                .find_map(|l| l.strip_prefix("MemAvailable:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
            if let Some(kb) = available {
                limit = limit.min(kb.saturating_mul(1024));
            }
        }
        for resource in [libc::RLIMIT_AS, libc::RLIMIT_DATA] {
            let mut r = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            // SAFETY: getrlimit writes the limit into `r`, which outlives the call.
            if unsafe { libc::getrlimit(resource, &mut r) } == 0
                && r.rlim_cur != libc::RLIM_INFINITY
            {
                limit = limit.min(r.rlim_cur);
            }
        }
    }
    limit
}

/// `bytes` as people read it: `8.0 GB`, `512 MB`, `3.2 kB`.
pub fn human(bytes: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} {}", units[u])
    } else {
        format!("{v:.1} {}", units[u])
    }
}

/// Check that `what`, made of `counts` multiplied together items of
/// `item_bytes` each, fits in this machine's memory; returns the number of
/// items. `what` names the request (`zeros(rows, cols)`).
pub fn check(what: &str, counts: &[usize], item_bytes: usize) -> Result<usize> {
    let items = counts
        .iter()
        .try_fold(1usize, |acc, &n| acc.checked_mul(n))
        .filter(|n| n.checked_mul(item_bytes).is_some());
    let total: f64 = counts.iter().map(|&n| n as f64).product::<f64>() * item_bytes as f64;
    let limit = request_limit();
    match items {
        Some(n) if (n as u128) * (item_bytes as u128) <= limit as u128 => Ok(n),
        _ => Err(Error::invalid(format!(
            "{what} would need {} ({} items of {item_bytes} bytes), more than the {} of memory this process can have",
            human(total),
            counts
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(" × "),
            human(limit as f64)
        ))),
    }
}

/// A buffer of `n` copies of `x` for `what`, or an error when it cannot be
/// had (checked against the machine's memory, then reserved fallibly).
pub fn filled(what: &str, n: usize, x: f64) -> Result<Vec<f64>> {
    check(what, &[n], std::mem::size_of::<f64>())?;
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        Error::invalid(format!(
            "{what}: could not allocate {} for {n} numbers",
            human(n as f64 * 8.0)
        ))
    })?;
    v.resize(n, x);
    Ok(v)
}

/// A `rows × cols` matrix of `x` for `what`, checked and reserved as
/// [`filled`] does (the product is checked before anything is allocated).
pub fn matrix(what: &str, rows: usize, cols: usize, x: f64) -> Result<crate::math::Matrix> {
    let cells = check(what, &[rows, cols], std::mem::size_of::<f64>())?;
    Ok(crate::math::Matrix::from_vec(
        rows,
        cols,
        filled(what, cells, x)?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_that_overflow_or_exceed_memory_are_refused_with_their_size() {
        assert_eq!(check("zeros(n)", &[1000], 8).unwrap(), 1000);
        let e = check("eye(n)", &[4294967296, 4294967296], 8)
            .unwrap_err()
            .to_string();
        assert!(e.contains("eye(n) would need 147.6 EB"), "{e}");
        assert!(e.contains("4294967296 × 4294967296"), "{e}");
        let e = check("zeros(n)", &[usize::MAX], 8).unwrap_err().to_string();
        assert!(e.contains("more than the"), "{e}");
        let too_big = (request_limit() / 8 + 1) as usize;
        assert!(check("zeros(n)", &[too_big], 8).is_err());
        assert_eq!(filled("ones(n)", 3, 1.0).unwrap(), vec![1.0; 3]);
        assert_eq!(human(8e9), "8.0 GB");
    }
}
