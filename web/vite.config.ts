import { readFileSync } from "node:fs";
import { fileURLToPath } from "node:url";
import { defineConfig, type Plugin } from "vite";

const paperCsv = fileURLToPath(new URL("../configs/paper/results.csv", import.meta.url));

// The paper's published numbers are bundled into the JS (src/paper.ts imports them); this also ships the
// file itself as dist/paper/results.csv so that people and scripts can fetch it from the daemon.
function paperResults(): Plugin {
  return {
    name: "socnav-paper-results",
    generateBundle() {
      this.emitFile({ type: "asset", fileName: "paper/results.csv", source: readFileSync(paperCsv, "utf8") });
    },
  };
}

// The daemon serves web/dist at "/" and "/ui/": relative asset URLs work under both.
export default defineConfig({
  base: "./",
  plugins: [paperResults()],
  build: {
    outDir: "dist",
    emptyOutDir: true,
    assetsInlineLimit: 0,
    chunkSizeWarningLimit: 400,
  },
  server: {
    fs: { allow: [".."] },
    proxy: {
      "/v1": "http://127.0.0.1:8080",
      "/healthz": "http://127.0.0.1:8080",
    },
  },
});
