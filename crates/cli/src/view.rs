//! `herd view`: one self-contained HTML page of episodes and learning curves
//! (`herd_view`), written to a file and, with `--serve`, served on localhost.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Episode records (.json), folders of records (`--record`, `--failures`) or run
    /// folders. The same case of several paths plays side by side.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// The test case each run folder's policy plays (annotated); without it a run folder
    /// gives its learning curves only.
    #[arg(long)]
    pub case: Option<u64>,
    /// The page to write.
    #[arg(long, default_value = "view.html")]
    pub out: PathBuf,
    /// Also serve the page on http://127.0.0.1:PORT/ until Ctrl-C, made afresh at each
    /// request (reload to see a run still training further on).
    #[arg(long)]
    pub serve: bool,
    /// The port of --serve.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
}

pub fn run(args: ViewArgs) -> anyhow::Result<()> {
    let html = page(&args)?;
    write_atomic(&args.out, html.as_bytes())?;
    eprintln!(
        "wrote {} ({} kB)",
        args.out.display(),
        html.len().div_ceil(1000)
    );
    if args.serve {
        serve(&args)?;
    }
    Ok(())
}

fn page(args: &ViewArgs) -> anyhow::Result<String> {
    let page = herd_view::collect(&args.paths, args.case)?;
    for e in &page.episodes {
        if let Some(err) = &e.error {
            eprintln!("warning: {err} (the page shows this in its place)");
        }
    }
    Ok(herd_view::render(&page))
}

fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("html.tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// A one-page HTTP server on loopback: every GET gets the page made anew.
fn serve(args: &ViewArgs) -> anyhow::Result<()> {
    let listener = TcpListener::bind(("127.0.0.1", args.port)).with_context(|| {
        format!(
            "--port {}: cannot listen on 127.0.0.1 (in use? choose another)",
            args.port
        )
    })?;
    eprintln!("serving on http://127.0.0.1:{}/ (Ctrl-C stops)", args.port);
    for stream in listener.incoming() {
        let Ok(mut stream) = stream else { continue };
        let mut request = String::new();
        if BufReader::new(&stream).read_line(&mut request).is_err() {
            continue;
        }
        let (status, body) = match page(args) {
            Ok(html) => ("200 OK", html),
            Err(e) => ("500 Internal Server Error", format!("herd view: {e:#}")),
        };
        let head = format!(
            "HTTP/1.1 {status}\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
            body.len()
        );
        let _ = stream
            .write_all(head.as_bytes())
            .and_then(|()| stream.write_all(body.as_bytes()));
    }
    Ok(())
}
