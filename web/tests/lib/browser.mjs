// Headless Debian Chromium driven by playwright-core, with a fresh profile per launch.
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

export const kChromium = process.env.CHROMIUM ?? "/usr/bin/chromium";
export const kArtifacts = join(dirname(fileURLToPath(import.meta.url)), "..", "artifacts");
export const kFlags = [
  "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
  "--disable-component-update", "--disable-sync", "--no-first-run",
];

export async function launch() {
  const profile = mkdtempSync(join(tmpdir(), "socnav-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: kChromium,
    headless: true,
    args: kFlags,
    viewport: { width: 1400, height: 1000 },
    deviceScaleFactor: 1,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => {
    if (m.type() === "error") errors.push(m.text());
  });
  return {
    context,
    page,
    errors,
    async close() {
      await context.close();
      rmSync(profile, { recursive: true, force: true });
    },
  };
}

export async function shot(page, name, fullPage = true) {
  mkdirSync(kArtifacts, { recursive: true });
  const path = join(kArtifacts, `${name}.png`);
  await page.screenshot({ path, fullPage });
  return path;
}

export async function shotOf(locator, name) {
  mkdirSync(kArtifacts, { recursive: true });
  const path = join(kArtifacts, `${name}.png`);
  await locator.screenshot({ path });
  return path;
}
