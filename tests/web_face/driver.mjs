// Drives Debian's chromium, headless, for tests/web_face and the web face bench: one JSON
// command per line on stdin, one JSON answer per line on stdout ({id, ok, value} or
// {id, ok: false, error}). The C++ tests say what to open, evaluate, wait for and capture;
// this script knows nothing of the face.
//
//   {"id": 1, "op": "open", "url": "http://127.0.0.1:8090/"}        -> value: page number
//   {"id": 2, "op": "eval", "page": 0, "expr": "1 + 1"}              -> value: the result
//   {"id": 3, "op": "wait", "page": 0, "expr": "...", "timeout_ms": 10000}
//        polls the expression on every animation frame until it is truthy -> value: it
//   {"id": 4, "op": "screenshot", "page": 0, "path": "/tmp/x.png"}
//   {"id": 5, "op": "close", "page": 0}
//   {"id": 6, "op": "quit"}
//
// The browser is /usr/bin/chromium (or $VITA_CHROMIUM), never one playwright downloads.
import { chromium } from "playwright-core";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { createInterface } from "node:readline";

const executablePath = process.env.VITA_CHROMIUM || "/usr/bin/chromium";
const profile = mkdtempSync(join(tmpdir(), "vita-chromium-"));
const args = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
              "--disable-component-update", "--disable-sync"];

function answer(reply) {
  process.stdout.write(JSON.stringify(reply) + "\n");
}

let context;
try {
  // A persistent context on a fresh profile folder: chromium starts with exactly
  // --user-data-dir=<fresh>, as the issue asks.
  context = await chromium.launchPersistentContext(profile, {
    executablePath, headless: true, args, viewport: { width: 800, height: 600 },
  });
} catch (e) {
  answer({ id: 0, ok: false, error: "cannot start " + executablePath + ": " + e.message });
  process.exit(1);
}
for (const p of context.pages()) await p.close();
const pages = [];
const consoleLines = [];

async function run(cmd) {
  const page = cmd.page === undefined ? null : pages[cmd.page];
  if (cmd.page !== undefined && !page) throw new Error("no page " + cmd.page);
  switch (cmd.op) {
    case "open": {
      const p = await context.newPage();
      p.on("console", (m) => consoleLines.push(m.text()));
      p.on("pageerror", (e) => consoleLines.push("page error: " + e.message));
      const response = await p.goto(cmd.url, { waitUntil: "load", timeout: cmd.timeout_ms || 15000 });
      pages.push(p);
      return { page: pages.length - 1, status: response ? response.status() : 0 };
    }
    case "eval":
      return await page.evaluate(cmd.expr);
    case "wait": {
      const handle = await page.waitForFunction(cmd.expr, null,
                                                { polling: "raf", timeout: cmd.timeout_ms || 10000 });
      return await handle.jsonValue();
    }
    case "screenshot":
      await page.screenshot({ path: cmd.path });
      return cmd.path;
    case "close":
      await page.close();
      return true;
    case "console":
      return consoleLines.slice();
    default:
      throw new Error("unknown op " + cmd.op);
  }
}

answer({ id: 0, ok: true, value: context.browser() ? context.browser().version() : "chromium" });
const input = createInterface({ input: process.stdin });
for await (const line of input) {
  if (!line.trim()) continue;
  let cmd;
  try {
    cmd = JSON.parse(line);
  } catch (e) {
    answer({ id: -1, ok: false, error: "not JSON: " + line });
    continue;
  }
  if (cmd.op === "quit") break;
  try {
    answer({ id: cmd.id, ok: true, value: (await run(cmd)) ?? null });
  } catch (e) {
    answer({ id: cmd.id, ok: false, error: e.message.split("\n")[0] });
  }
}
await context.close();
rmSync(profile, { recursive: true, force: true });
