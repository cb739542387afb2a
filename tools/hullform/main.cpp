// hullform: the offline command line of the line-heating cell's geometry.

#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace {

// "A,B" into two numbers (CLI11 parses the comma list; this checks the count).
template <std::size_t N>
void add_tuple(CLI::App* app, const std::string& name, std::array<double, N>& target,
               const std::string& help) {
  app->add_option(name, target, help)->delimiter(',');
}

// "NxM" (e.g. 30x30) into two positive counts, as a CLI11 option.
void add_grid(CLI::App* app, const std::string& name, std::array<int, 2>& target,
              const std::string& help) {
  app->add_option_function<std::string>(
         name,
         [&target, name](const std::string& text) {
           const auto x = text.find_first_of("xX");
           std::size_t used_a = 0, used_b = 0;
           try {
             if (x == std::string::npos) throw std::invalid_argument(text);
             target[0] = std::stoi(text.substr(0, x), &used_a);
             target[1] = std::stoi(text.substr(x + 1), &used_b);
           } catch (const std::exception&) {
             throw CLI::ValidationError(name, "expected NxM (two counts, e.g. 30x30), got " + text);
           }
           if (used_a != x || used_b != text.size() - x - 1 || target[0] < 2 || target[1] < 2) {
             throw CLI::ValidationError(name,
                                        "expected NxM with counts of at least 2, got " + text);
           }
         },
         help)
      ->type_name("NxM");
}

}  // namespace

int main(int argc, char** argv) {
  using namespace hullform::tools;
  CLI::App app{
      "hullform: geometry of the line-heating forming cell (Park, Shin & Ko 2007).\n"
      "Lengths in millimetres; surfaces from native YAML, IGES or STEP; points from "
      "XYZ/CSV or PLY."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "hullform 0.1.0");

  InfoOptions info;
  auto* info_cmd = app.add_subcommand(
      "info", "Degrees, net size, bounding box, area and curvature ranges of a surface");
  info_cmd->add_option("SURFACE", info.surface_file, "surface file (.yaml, .igs/.iges, .stp/.step)")
      ->required();
  info_cmd
      ->add_option("--surface", info.surface_index,
                   "which B-spline surface of the file (from 0, file order)")
      ->check(CLI::NonNegativeNumber);
  info_cmd->add_flag("--json", info.json, "print one JSON object");

  ProjectOptions project;
  auto* project_cmd = app.add_subcommand(
      "project",
      "Footpoint of every point on the surface: CSV u,v,x,y,z,distance_mm,signed_mm,region");
  project_cmd->add_option("SURFACE", project.surface_file, "surface file")->required();
  project_cmd->add_option("POINTS", project.points_file, "point file (.xyz/.txt/.csv/.asc or .ply)")
      ->required();
  project_cmd->add_option("--surface", project.surface_index, "which B-spline surface of the file")
      ->check(CLI::NonNegativeNumber);
  project_cmd->add_flag(
      "--summary", project.summary,
      "print the deviation statistics as one JSON object (instead of the CSV, or beside --out)");
  project_cmd
      ->add_option("--threads", project.threads,
                   "worker threads (0: all cores); results do not depend on it")
      ->check(CLI::NonNegativeNumber);
  project_cmd->add_option("--out", project.out_file,
                          "write the CSV to this file instead of stdout");

  ExtractOptions extract;
  auto* extract_cmd = app.add_subcommand(
      "extract", "Cut a plate from a hull surface as an exact sub-patch, in millimetres");
  extract_cmd->add_option("HULL", extract.hull_file, "hull surface file")->required();
  extract_cmd->add_option("--surface", extract.surface_index, "which B-spline surface of the file")
      ->check(CLI::NonNegativeNumber);
  add_tuple(extract_cmd, "--u", extract.u_window, "A,B: u window, normalised to [0,1]");
  add_tuple(extract_cmd, "--v", extract.v_window, "C,D: v window, normalised to [0,1]");
  extract_cmd->add_option("--out", extract.out_file, "plate file to write (.yaml)")->required();

  SampleCommandOptions sample;
  auto* sample_cmd = app.add_subcommand(
      "sample",
      "Synthetic scan of a surface (random or gridded profiles), optionally moved rigidly");
  sample_cmd->add_option("SURFACE", sample.surface_file, "surface file")->required();
  sample_cmd->add_option("--surface", sample.surface_index, "which B-spline surface of the file")
      ->check(CLI::NonNegativeNumber);
  sample_cmd->add_option("--count", sample.count, "number of points")->required();
  sample_cmd->add_option("--noise-mm", sample.noise_mm,
                         "Gaussian noise along the normal, sigma in mm");
  sample_cmd->add_option("--seed", sample.seed, "random seed");
  add_tuple(sample_cmd, "--rotate-deg", sample.rotate_deg,
            "RX,RY,RZ: rotations about the fixed X, Y, Z axes, applied in that order");
  add_tuple(sample_cmd, "--translate-mm", sample.translate_mm,
            "X,Y,Z: translation after the rotation");
  sample_cmd->add_flag("--grid", sample.grid, "profiles: rows of points at even parameter steps");
  sample_cmd
      ->add_option("--out", sample.out_file, "point file to write (.ply binary, else XYZ text)")
      ->required();

  CompareOptions compare;
  auto* compare_cmd = app.add_subcommand(
      "compare", "Register a scan onto its design from any placement and report the deviation");
  compare_cmd->add_option("DESIGN", compare.design_file, "design surface file")->required();
  compare_cmd
      ->add_option("SCAN", compare.scan_file, "scan point file (.xyz/.csv or .ply), any placement")
      ->required();
  compare_cmd
      ->add_option("--surface", compare.surface_index, "which B-spline surface of the design file")
      ->check(CLI::NonNegativeNumber);
  compare_cmd->add_option("--method", compare.method,
                          "point-to-plane (default) | paper (Besl-McKay ICP, Horn) | minimax");
  compare_cmd->add_option("--robust", compare.robust,
                          "outlier weighting: none | trim (default) | huber | tukey");
  compare_cmd->add_option("--trim-fraction", compare.trim_fraction,
                          "share of points the trimmed fit of --robust trim keeps (default 0.95)");
  compare_cmd->add_option(
      "--reweight-sigmas", compare.reweight_sigmas,
      "--robust trim then keeps every point within this many noise sigmas of the trimmed fit and "
      "ends on them by least squares (default 3; 0 = the trimmed fit is the answer)");
  compare_cmd->add_option("--edge-weight", compare.edge_weight,
                          "weight of points within --edge-band-mm of the plate's edge (default 1)");
  compare_cmd->add_option("--edge-band-mm", compare.edge_band_mm,
                          "width of the edge band (default 50 mm)");
  compare_cmd->add_option("--tolerance-mm", compare.tolerance_mm,
                          "acceptance: max deviation (default 10 mm)");
  compare_cmd->add_option("--noise-mm", compare.noise_mm,
                          "scanner noise sigma for the pose uncertainty (default: estimated)");
  compare_cmd->add_option("--hint", compare.hint_file,
                          "JSON file with the known placement {\"cell_from_design\": 4x4}");
  compare_cmd->add_option("--report", compare.report_dir,
                          "write the report (maps, templates, index.html) to this folder");
  compare_cmd
      ->add_option("--frame-lines", compare.frame_lines,
                   "virtual template positions, normalised u in (0,1), comma separated")
      ->delimiter(',');
  compare_cmd
      ->add_option("--frame-line-count", compare.frame_line_count,
                   "evenly spaced virtual templates when --frame-lines is not given (default 5)")
      ->check(CLI::PositiveNumber);
  compare_cmd->add_flag("--json", compare.json, "print one JSON object");
  compare_cmd->add_option("--threads", compare.threads, "worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);

  DevelopOptions develop;
  auto* develop_cmd = app.add_subcommand("develop",
                                         "Flatten the design RA into the developed plate RB (least "
                                         "in-plane strain) and place RA above it");
  develop_cmd->add_option("DESIGN", develop.design_file, "design surface file")->required();
  develop_cmd
      ->add_option("--surface", develop.surface_index, "which B-spline surface of the design file")
      ->check(CLI::NonNegativeNumber);
  add_grid(develop_cmd, "--nodes", develop.nodes,
           "node grid rows x cols over RA's parameters (default 30x30)");
  develop_cmd
      ->add_option("--out", develop.out_file,
                   "developed plate RB to write (.yaml, reference frame, RA's parameterisation)")
      ->required();
  develop_cmd->add_option(
      "--map", develop.map_file,
      "also write the node map CSV i,j,u,v,a_xyz,b_xyz,strain_major,strain_minor");
  develop_cmd
      ->add_option(
          "--thickness-mm", develop.thickness_mm,
          "the design is the face of a plate this thick, up in the reference frame: develop the "
          "plate's mid-surface (bending keeps its length), in RA's parameterisation")
      ->check(CLI::PositiveNumber);
  develop_cmd->add_option("--threads", develop.threads, "worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);

  FitOptions fit;
  auto* fit_cmd = app.add_subcommand("fit",
                                     "Approximate a scan by a B-spline surface RD (least squares, "
                                     "smoothing, parameter correction)");
  fit_cmd->add_option("SCAN", fit.scan_file, "scan point file (.xyz/.csv or .ply)")->required();
  add_grid(fit_cmd, "--ctrl", fit.ctrl, "control net NUxNV (uniform clamped knots)");
  fit_cmd->add_option("--degree", fit.degree, "degree in u and v (default 3)")
      ->check(CLI::Range(1, 9));
  fit_cmd->add_option("--parameterization", fit.parameterization,
                      "auto (default) | chordal (profiles) | base-surface");
  fit_cmd->add_option("--knots-like", fit.knots_like_file,
                      "reuse this surface's degrees, knots (and net size unless --ctrl)");
  fit_cmd->add_option(
      "--base", fit.base_file,
      "base surface for base-surface parameterisation (default: the scan's best-fit plane)");
  fit_cmd->add_option("--out", fit.out_file, "RD to write (.yaml)")->required();
  fit_cmd->add_option("--threads", fit.threads, "worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);

  MapOptions map;
  auto* map_cmd = app.add_subcommand(
      "map",
      "Align a scan between RA and RB, fit RD, and write the node correspondences for the planner");
  map_cmd->add_option("--design", map.design_file, "design surface RA")->required();
  map_cmd
      ->add_option("--developed", map.developed_file, "developed plate RB (from hullform develop)")
      ->required();
  map_cmd->add_option("--scan", map.scan_file, "scan point file C, any placement")->required();
  map_cmd->add_option("--measured", map.measured_file,
                      "measured surface RD in the scan's frame (default: fit it)");
  map_cmd->add_option("--surface", map.surface_index, "which B-spline surface of the design file")
      ->check(CLI::NonNegativeNumber);
  add_grid(map_cmd, "--nodes", map.nodes, "node grid rows x cols (default 30x30)");
  add_grid(map_cmd, "--ctrl", map.ctrl,
           "RD's control net when fitted (default: the design's layout)");
  map_cmd->add_option("--out", map.out_file, "mapping CSV to write")->required();
  map_cmd
      ->add_option(
          "--side-up", map.side_up,
          "auto (default: the best fit) | design (the design's face is up) | other (the plate lies "
          "turned over); give it for a still flat plate, which fits about as well either way up")
      ->check(CLI::IsMember({"auto", "design", "other"}));
  map_cmd->add_option("--threads", map.threads, "worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);

  PlanCommandOptions plan;
  auto* plan_cmd = app.add_subcommand(
      "plan", "Plan the next heating job (lines, speeds, side, turn-over) from a mapping CSV");
  plan_cmd->add_option("--design", plan.design_file, "design surface RA the map was made from")
      ->required();
  plan_cmd->add_option("--map", plan.map_file, "mapping CSV from hullform map")->required();
  plan_cmd->add_option("--surface", plan.surface_index, "which B-spline surface of the design file")
      ->check(CLI::NonNegativeNumber);
  plan_cmd->add_option("--thickness-mm", plan.thickness_mm,
                       "plate thickness (default 29 mm, the paper's sample plate)");
  plan_cmd->add_option("--model", plan.model_file,
                       "process-model YAML of this cell (default: the starting constants)");
  plan_cmd->add_option("--placement", plan.placement_file,
                       "JSON with cell_from_plate, or hullform map's output (reference_from_scan); "
                       "default: plate frame = cell frame");
  plan_cmd->add_option("--gain", plan.gain,
                       "share of the required change this job asks for, in (0, 1] (default 0.9)");
  plan_cmd
      ->add_option("--power-kw", plan.power_kw,
                   "head power for every pass (default: the machine's maximum, 90 kW)")
      ->check(CLI::PositiveNumber);
  plan_cmd
      ->add_option("--scanned-face", plan.scanned_face,
                   "auto (default: from --placement, bottom when the plate lies turned over) | top "
                   "(the face the design describes) | bottom")
      ->check(CLI::IsMember({"auto", "top", "bottom"}));
  plan_cmd->add_option("--plate-id", plan.plate_id,
                       "plate id written into the job (default: the design file's name)");
  plan_cmd->add_option("--out", plan.out_file, "heating job JSON to write")->required();

  RegistersOptions registers;
  auto* registers_cmd =
      app.add_subcommand("registers", "Print a register map (config/registers/*.yaml) as a table");
  registers_cmd->add_option("MAP", registers.map_file, "register map YAML")->required();
  auto* markdown_flag =
      registers_cmd->add_flag("--markdown", registers.markdown, "a Markdown table (the README's)");
  registers_cmd
      ->add_flag("--json", registers.json, "one JSON object: device, word_order, registers")
      ->excludes(markdown_flag);

  auto* device_cmd = app.add_subcommand(
      "device", "Commissioning: read a device, scan, run a job, over the cell file's links");
  device_cmd->require_subcommand(1);
  DeviceReadOptions device_read;
  auto* device_read_cmd =
      device_cmd->add_subcommand("read", "Every register of a device's map, decoded, with quality");
  device_read_cmd->add_option("CELL", device_read.cell_file, "cell configuration YAML")->required();
  device_read_cmd->add_option("DEVICE", device_read.device, "gantry | head")
      ->required()
      ->check(CLI::IsMember({"gantry", "head"}));
  device_read_cmd->add_flag("--json", device_read.json, "one JSON object");
  device_read_cmd->add_option("--set", device_read.overrides,
                              "override a cell file key: dotted.key=value (repeatable)");
  DeviceScanOptions device_scan;
  auto* device_scan_cmd = device_cmd->add_subcommand(
      "scan", "Home the gantry, scan an area and write the points (cell frame) to a file");
  device_scan_cmd->add_option("CELL", device_scan.cell_file, "cell configuration YAML")->required();
  device_scan_cmd->add_option("--out", device_scan.out_file, "point file to write (PLY)")
      ->required();
  device_scan_cmd
      ->add_option("--area", device_scan.area,
                   "X0,Y0,X1,Y1 in the cell frame, mm (default 0,-1500,3000,1500)")
      ->delimiter(',');
  device_scan_cmd
      ->add_option("--spacing-mm", device_scan.spacing_mm,
                   "distance between profiles and between points (default 20)")
      ->check(CLI::PositiveNumber);
  device_scan_cmd->add_option("--set", device_scan.overrides,
                              "override a cell file key: dotted.key=value (repeatable)");
  DeviceRunJobOptions device_job;
  auto* device_job_cmd = device_cmd->add_subcommand(
      "run-job", "Upload, verify and run a heating job on the head; Ctrl-C aborts it");
  device_job_cmd->add_option("CELL", device_job.cell_file, "cell configuration YAML")->required();
  device_job_cmd->add_option("JOB", device_job.job_file, "heating job JSON (hullform plan)")
      ->required();
  device_job_cmd->add_flag("--confirm", device_job.confirm, "really heat the plate");
  device_job_cmd->add_option("--job-id", device_job.job_id, "the job's id on the head (default 1)")
      ->check(CLI::Range(1u, 0xFFFFFFFFu));
  device_job_cmd->add_option("--set", device_job.overrides,
                             "override a cell file key: dotted.key=value (repeatable)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);
    return status == 0 ? kExitOk : kExitUsage;
  }
  if (*info_cmd) return run_info(info);
  if (*project_cmd) return run_project(project);
  if (*extract_cmd) return run_extract(extract);
  if (*sample_cmd) return run_sample(sample);
  if (*compare_cmd) return run_compare(compare);
  if (*develop_cmd) return run_develop(develop);
  if (*fit_cmd) return run_fit(fit);
  if (*map_cmd) return run_map(map);
  if (*plan_cmd) return run_plan(plan);
  if (*registers_cmd) return run_registers(registers);
  if (*device_read_cmd) return run_device_read(device_read);
  if (*device_scan_cmd) return run_device_scan(device_scan);
  if (*device_job_cmd) return run_device_run_job(device_job);
  return kExitUsage;
}
