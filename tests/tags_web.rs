//! The team's tags over the web port (issue 29), against a real `motionmapd` with tokens:
//! `/api/tags` lists for read tokens, POST and DELETE need edit (403 otherwise), a change must
//! be sent as JSON, the rules give 400 naming them, an unknown id 404, and `tags=` narrows
//! `/api/search` and `/api/like`.

use motionmap_engine::synth;
use motionmap_testkit::{Daemon, cli_json, http_request, temp_dir};
use serde_json::{Value, json};
use std::time::{Duration, Instant};

const TOKENS: &str = "ann admin ann-s3cret-1\ned edit ed-s3cret-22\nrob read rob-s3cret-333\n";

/// One request with a bearer token; (status, body as JSON or null).
fn http(
    base: &str,
    method: &str,
    path: &str,
    token: &str,
    body: Option<(&str, &str)>,
) -> (u16, Value) {
    let reply = http_request(base, method, path, Some(token), body);
    let json = serde_json::from_slice(&reply.body).unwrap_or(Value::Null);
    (reply.status, json)
}

#[test]
fn tags_over_the_web_port_keep_the_roles_and_the_rules() {
    let dir = temp_dir("tags-web");
    let archive = dir.join("takes");
    synth::archive(&archive, 4, 160, 3).expect("write the archive");
    let tokens = dir.join("tokens");
    std::fs::write(&tokens, TOKENS).unwrap();
    let daemon = Daemon::start(
        &archive,
        &dir.join("db.redb"),
        &["--epochs", "30", "--token-file", tokens.to_str().unwrap()],
    );
    let web = daemon.http.as_str();
    let (rob, ed) = ("rob-s3cret-333", "ed-s3cret-22");
    let t = Instant::now();
    let file = loop {
        let s = cli_json(&daemon.url, &["--token", rob, "status"]);
        if s["files_indexed"] == 4 && s["generation"].as_u64() >= Some(1) && s["training"] == false
        {
            let files = cli_json(&daemon.url, &["--token", rob, "files"]);
            break files[0]["path"].as_str().unwrap().to_string();
        }
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "{}",
            daemon.log_text()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let new =
        json!({"file": file, "start": 10, "end": 40, "tags": ["Web Pick"], "note": "from curl"})
            .to_string();
    let as_json = Some(("application/json", new.as_str()));

    let (status, body) = http(web, "POST", "/api/tags", rob, as_json);
    assert_eq!(status, 403, "{body}");
    assert!(body["error"].as_str().unwrap().contains("rob"), "{body}");
    let (status, body) = http(
        web,
        "POST",
        "/api/tags",
        ed,
        Some(("text/plain", new.as_str())),
    );
    assert_eq!(status, 415, "a change is JSON only: {body}");
    let long = json!({"file": file, "tags": ["x".repeat(65)]}).to_string();
    let (status, body) = http(
        web,
        "POST",
        "/api/tags",
        ed,
        Some(("application/json", &long)),
    );
    assert_eq!(status, 400);
    assert!(
        body["error"].as_str().unwrap().contains("at most 64"),
        "{body}"
    );
    let unknown = json!({"file": "nope.bvh", "tags": ["x"]}).to_string();
    assert_eq!(
        http(
            web,
            "POST",
            "/api/tags",
            ed,
            Some(("application/json", &unknown))
        )
        .0,
        404
    );

    let (status, tag) = http(web, "POST", "/api/tags", ed, as_json);
    assert_eq!(status, 200, "{tag}");
    assert_eq!(
        (tag["author"].clone(), tag["tags"].clone()),
        (json!("ed"), json!(["web pick"]))
    );
    assert_eq!(
        (
            tag["start"].as_u64(),
            tag["end"].as_u64(),
            tag["orphan"].clone()
        ),
        (Some(10), Some(40), json!(false))
    );
    let (status, listed) = http(web, "GET", "/api/tags?tags=WEB%20PICK", rob, None);
    assert_eq!(status, 200);
    assert_eq!(listed["tags"].as_array().unwrap().len(), 1, "{listed}");
    assert_eq!(listed["tags"][0]["id"], tag["id"]);
    assert_eq!(
        http(web, "GET", "/api/tags?tag=x", rob, None).0,
        400,
        "unknown parameter"
    );

    // tags= narrows the searches: every segment overlaps frames 10..=40 of the take.
    let node = cli_json(
        &daemon.url,
        &["--token", rob, "locate", "--file", &file, "--frame", "20"],
    )["node"]
        .clone();
    let search = format!("/api/search?keys={node}&threshold=0.5&limit=1000&tags=web%20pick");
    let (status, found) = http(web, "GET", &search, rob, None);
    assert_eq!(status, 200, "{found}");
    let segments = found["segments"].as_array().unwrap();
    assert!(!segments.is_empty(), "{found}");
    for s in segments {
        assert_eq!(s["file"].as_str(), Some(file.as_str()), "{s}");
        assert!(
            s["start"].as_u64() <= Some(40) && s["end"].as_u64() >= Some(10),
            "{s}"
        );
    }
    let like = format!("/api/like?file={file}&start=10&end=40&limit=1000&tags=web%20pick");
    let (status, liked) = http(web, "GET", &like, rob, None);
    assert_eq!(status, 200, "{liked}");
    assert!(
        liked["segments"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["file"].as_str() == Some(file.as_str()))
    );

    let path = format!("/api/tags/{}", tag["id"]);
    assert_eq!(http(web, "DELETE", &path, rob, None).0, 403);
    let (status, removed) = http(web, "DELETE", &path, ed, None);
    assert_eq!((status, removed["id"].clone()), (200, tag["id"].clone()));
    assert_eq!(http(web, "DELETE", &path, ed, None).0, 404);
    assert_eq!(http(web, "DELETE", "/api/tags/abc", ed, None).0, 400);
    let log = daemon.log_text();
    assert!(
        log.lines()
            .any(|l| l.contains("tag removed") && l.contains("token=ed")),
        "{log}"
    );
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
}
