//! Civil UTC date and time of a Unix time, for file names and certificate validity windows.
//!
//! The proleptic Gregorian calendar by H. Hinnant's `civil_from_days` ("chrono-Compatible Low-Level
//! Date Algorithms", 2013): days since 1970-01-01 shifted to an era starting on 0000-03-01, split
//! into 400-year eras of 146,097 days, then year of era, day of year and month from March.

/// A UTC instant broken down: year, month 1–12, day 1–31, hour, minute, second.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Civil {
    /// Year (proleptic Gregorian).
    pub year: i64,
    /// Month, 1–12.
    pub month: i64,
    /// Day of the month, 1–31.
    pub day: i64,
    /// Hour, 0–23.
    pub hour: i64,
    /// Minute, 0–59.
    pub minute: i64,
    /// Second, 0–59.
    pub second: i64,
}

/// The civil UTC time of `unix` seconds since 1970-01-01T00:00:00Z.
pub fn civil(unix: i64) -> Civil {
    let (days, secs) = (unix.div_euclid(86_400), unix.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    Civil {
        year: yoe + era * 400 + i64::from(month <= 2),
        month,
        day,
        hour: secs / 3600,
        minute: secs / 60 % 60,
        second: secs % 60,
    }
}

/// Seconds since the Unix epoch now (0 if the clock is before it).
pub fn now_unix() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_matches_known_instants() {
        // The epoch; 2000-02-29 (a leap day of a century leap year) is 951782400;
        // `date -u -d @1700000000` is 2023-11-14 22:13:20; one second before the epoch.
        let c = |y, mo, d, h, mi, s| Civil {
            year: y,
            month: mo,
            day: d,
            hour: h,
            minute: mi,
            second: s,
        };
        assert_eq!(civil(0), c(1970, 1, 1, 0, 0, 0));
        assert_eq!(civil(951_782_400), c(2000, 2, 29, 0, 0, 0));
        assert_eq!(civil(1_700_000_000), c(2023, 11, 14, 22, 13, 20));
        assert_eq!(civil(-1), c(1969, 12, 31, 23, 59, 59));
    }
}
