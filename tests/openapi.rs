//! api/openapi.json is the document the code generates (utoipa). Regenerate it with
//! `GAINTUNE_WRITE_OPENAPI=1 cargo test --test openapi`.

use gaintune::service::ApiDoc;
use utoipa::OpenApi;

#[test]
fn the_committed_openapi_document_matches_the_code() {
    let generated = ApiDoc::openapi().to_pretty_json().expect("serialises") + "\n";
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/api/openapi.json");
    if std::env::var_os("GAINTUNE_WRITE_OPENAPI").is_some() {
        std::fs::write(path, &generated).expect("write api/openapi.json");
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == generated,
        "api/openapi.json differs from the generated document: run GAINTUNE_WRITE_OPENAPI=1 cargo test --test openapi"
    );
}

#[test]
fn every_operation_documents_its_errors_and_has_an_example() {
    let doc = serde_json::to_value(ApiDoc::openapi()).expect("JSON");
    assert_eq!(doc["openapi"], "3.1.0");
    for path in ["/v1/tune", "/v1/check", "/v1/simulate", "/v1/bounds"] {
        let op = &doc["paths"][path]["post"];
        for status in ["200", "400", "401", "413", "422", "503"] {
            assert!(
                op["responses"].get(status).is_some(),
                "{path} lacks {status}"
            );
        }
        let example = &op["requestBody"]["content"]["application/json"]["example"];
        assert!(example.is_object(), "{path} has no request example");
    }
}
