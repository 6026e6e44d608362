//! Bearer-token check for writes. The token is compared in constant time (`subtle`) and never
//! logged; the `Authorization` header is marked sensitive for the trace layer.

use axum::extract::FromRequestParts;
use axum::http::StatusCode;
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;
use subtle::ConstantTimeEq;

use super::AppState;
use super::error::ApiError;

/// Proof that the request carried the right `Authorization: Bearer TOKEN`.
#[derive(Debug, Clone, Copy)]
pub struct WriteAuth;

/// True when `presented` equals `token`, in time independent of where they differ.
pub fn token_matches(presented: &[u8], token: &[u8]) -> bool {
    // ct_eq on slices of different lengths is false without comparing bytes; only the length
    // leaks, and a token's length is no secret
    bool::from(presented.ct_eq(token))
}

impl FromRequestParts<AppState> for WriteAuth {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let unauthorized = |m: &str| ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", m);
        let Some(value) = parts.headers.get(AUTHORIZATION) else {
            return Err(unauthorized(
                "this operation needs an `Authorization: Bearer TOKEN` header",
            ));
        };
        let bytes = value.as_bytes();
        let presented = bytes
            .strip_prefix(b"Bearer ")
            .or_else(|| bytes.strip_prefix(b"bearer "))
            .ok_or_else(|| unauthorized("the Authorization header must be `Bearer TOKEN`"))?;
        if token_matches(presented, state.token.as_bytes()) {
            Ok(WriteAuth)
        } else {
            Err(unauthorized("wrong token"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::token_matches;

    #[test]
    fn compares_whole_tokens() {
        assert!(token_matches(b"abc", b"abc"));
        assert!(!token_matches(b"abd", b"abc"));
        assert!(!token_matches(b"ab", b"abc"));
        assert!(!token_matches(b"", b"abc"));
    }
}
