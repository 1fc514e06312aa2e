//! Where deliveries may go. A webhook URL is the tenant's, but the request leaves from
//! inside the operator's network: without a filter, a subscription to
//! `http://169.254.169.254/` or `http://10.0.0.5:5432/` would make the service probe or
//! attack what only it can reach (server-side request forgery). Addresses that are not
//! globally routable are refused unless an allow-list setting names them
//! (`--webhook-allow-cidr`), both for literal addresses and for every address a name
//! resolves to, at the moment of connecting (so that a name cannot be re-pointed between
//! the check and the connection).

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};

use ipnet::IpNet;

/// Whether `ip` is a globally routable unicast address (svix's list).
pub fn is_public(ip: IpAddr) -> bool {
    match ip.to_canonical() {
        IpAddr::V4(v4) => is_public_v4(v4),
        IpAddr::V6(v6) => is_public_v6(v6),
    }
}

fn is_public_v4(ip: Ipv4Addr) -> bool {
    let [a, b, c, _] = ip.octets();
    !(ip.is_private()
        || ip.is_loopback()
        || ip.is_link_local()
        || ip.is_broadcast()
        || ip.is_multicast()
        || ip.is_documentation()
        || ip.is_unspecified()
        || a == 0
        || (a == 100 && (64..128).contains(&b))
        || (a == 192 && b == 0 && c == 0)
        || (a == 192 && b == 88 && c == 99)
        || (a == 198 && (b == 18 || b == 19))
        || a >= 240)
}

fn is_public_v6(ip: Ipv6Addr) -> bool {
    let s = ip.segments();
    !(ip.is_loopback()
        || ip.is_unspecified()
        || ip.is_multicast()
        || (s[0] & 0xffc0) == 0xfe80
        || (s[0] & 0xfe00) == 0xfc00
        || (s[0] == 0x2001 && s[1] == 0x0db8)
        || (s[0] == 0x3fff && (s[1] & 0xf000) == 0)
        || (s[0] == 0x0100 && s[1] == 0 && s[2] == 0 && s[3] == 0)
        || s[0] == 0x2002
        || (s[0] == 0x0064 && s[1] == 0xff9b)
        || s[0] == 0x5f00)
}

/// The delivery policy: public addresses, and the allow-listed networks.
#[derive(Debug, Clone, Default)]
pub struct AddressPolicy {
    /// Private or loopback networks deliveries may reach.
    pub allow: Vec<IpNet>,
}

impl AddressPolicy {
    /// Whether a delivery may connect to `ip`.
    pub fn allows(&self, ip: IpAddr) -> bool {
        let ip = ip.to_canonical();
        is_public(ip) || self.allow.iter().any(|net| net.contains(&ip))
    }
}

/// Checks a subscription's URL as written: http or https, a host, no user name or
/// password; a literal address must be allowed. The error says what to change.
pub fn check_url(url: &str, policy: &AddressPolicy) -> Result<reqwest::Url, String> {
    let parsed = reqwest::Url::parse(url).map_err(|e| format!("url: `{url}` is not a URL: {e}"))?;
    if !matches!(parsed.scheme(), "http" | "https") {
        return Err(format!(
            "url: `{}` is not http or https: deliveries are HTTP POST requests",
            parsed.scheme()
        ));
    }
    if !parsed.username().is_empty() || parsed.password().is_some() {
        return Err(
            "url: give no user name or password in the URL; verify the signature instead".into(),
        );
    }
    let literal = match parsed.host() {
        None => return Err("url: no host".into()),
        Some(url::Host::Ipv4(v4)) => Some(IpAddr::V4(v4)),
        Some(url::Host::Ipv6(v6)) => Some(IpAddr::V6(v6)),
        Some(url::Host::Domain(_)) => None,
    };
    if let Some(ip) = literal {
        if !policy.allows(ip) {
            return Err(format!(
                "url: {ip} is a private, loopback or reserved address, which deliveries may reach only when the server allows it (--webhook-allow-cidr)"
            ));
        }
    }
    Ok(parsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn private_addresses_are_refused_unless_allowed() {
        let none = AddressPolicy::default();
        for url in [
            "http://127.0.0.1:9000/hook",
            "http://[::1]/",
            "http://[::ffff:127.0.0.1]/",
            "http://169.254.169.254/latest/meta-data",
            "http://10.1.2.3/",
            "http://192.168.0.1/",
            "http://100.64.0.1/",
            "http://[fd00::1]/",
        ] {
            assert!(check_url(url, &none).is_err(), "{url}");
        }
        assert!(check_url("https://93.184.215.14/hook", &none).is_ok());
        assert!(check_url("https://hooks.example.com/x", &none).is_ok());
        let loopback = AddressPolicy {
            allow: vec!["127.0.0.1/32".parse().unwrap()],
        };
        assert!(check_url("http://127.0.0.1:9000/hook", &loopback).is_ok());
        assert!(check_url("http://[::ffff:127.0.0.1]:9000/", &loopback).is_ok());
        assert!(check_url("http://10.1.2.3/", &loopback).is_err());
        let e = check_url("ftp://example.com/", &none).unwrap_err();
        assert!(e.contains("not http or https"), "{e}");
        assert!(check_url("https://user:pw@example.com/", &none).is_err());
        assert!(check_url("not a url", &none).is_err());
    }
}
