# Re-tune and re-check a fleet of request files on every change, fail the build when
# a job no longer comes to what it should (certified, or what its file's "expect"
# says), publish the JUnit report and post what changed.
# Copy to .github/workflows/gaintune.yml in the repository that keeps the requests
# (here examples/ci/fleet: one file per arm, payload and task, each with its "kind";
# the two jobs kept to show a refusal say so with "expect", so the fleet starts green).
name: gaintune fleet
on:
  pull_request:
  push:
    branches: [main]
permissions:
  contents: read
  checks: write          # the JUnit report as a check run
  pull-requests: write   # the comparison as a comment
jobs:
  fleet:
    runs-on: ubuntu-latest
    strategy:
      matrix:
        shard: [1, 2]    # gaintune batch --shard I/N: a stable split by file path
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - name: Install gaintune
        # From this checkout (gaintune's own repository). In a repository of your own
        # requests: cargo install --locked --git <gaintune's repository URL> gaintune
        run: cargo install --locked --path .
      - name: The report of main, to compare with
        uses: dawidd6/action-download-artifact@v6
        with:
          branch: main
          name: gaintune-report-${{ matrix.shard }}
          path: previous
        continue-on-error: true
      - name: Run the fleet
        run: |
          compare=""
          if [ -f previous/report.json ]; then
            compare="--compare previous/report.json --markdown changes.md"
          fi
          gaintune batch examples/ci/fleet --shard ${{ matrix.shard }}/2 \
            --out report.json --junit report.xml $compare
      - name: Publish the JUnit report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: report.xml
      - name: Post what changed
        if: always() && github.event_name == 'pull_request' && hashFiles('changes.md') != ''
        # A pull request from a fork gets a read-only token: the comment is a courtesy,
        # never the build's verdict.
        continue-on-error: true
        run: gh pr comment ${{ github.event.pull_request.number }} --body-file changes.md
        env:
          GH_TOKEN: ${{ github.token }}
      - name: Keep the report for the next run
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: gaintune-report-${{ matrix.shard }}
          path: report.json
