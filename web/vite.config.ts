import { defineConfig } from "vite";

// The daemon serves web/dist at "/" and "/ui/": relative asset URLs work under both.
// The paper's published numbers (configs/paper/results.csv) are bundled into the JS at build time.
export default defineConfig({
  base: "./",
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
