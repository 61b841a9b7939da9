# Prepares the LIGGGHTS tree that the build compiles:
#   pristine 3.8.x source  ->  merged tree (stock + patches + src_plugin)  ->  generated style headers.
#
# The pristine source is either a user's tree (LIGGGHTS_SOURCE_DIR) or Debian's source package
# liggghts 3.8.0+repack1, fetched once into a cache outside the build directory and verified
# by its SHA-256 before anything is unpacked.
#
# Every copy below writes a file only when its content or timestamp changed, so that a re-run
# of the configure step does not make `make` rebuild the world.

set(LIGGGHTS_TARBALL_NAME "liggghts_3.8.0+repack1.orig.tar.xz")
set(LIGGGHTS_TARBALL_SHA256 "c18721d9a870c5170f03b91e4f1ffe13335c66ed1f0ff2c64ebd3be91c37867a")

# --- pristine source --------------------------------------------------------------------------

function(flexchain_check_liggghts_tree src_dir what)
  foreach(required lammps.cpp Make.sh version_liggghts.txt pair_gran.cpp)
    if(NOT EXISTS "${src_dir}/${required}")
      message(FATAL_ERROR
        "${what} '${src_dir}' is not a LIGGGHTS src/ tree: '${required}' is missing.\n"
        "Expected the src/ directory of LIGGGHTS-PUBLIC 3.8.x (it holds lammps.cpp, Make.sh, "
        "version_liggghts.txt and pair_gran.cpp).")
    endif()
  endforeach()
  file(STRINGS "${src_dir}/version_liggghts.txt" version LIMIT_COUNT 1)
  if(NOT version MATCHES "^3\\.8(\\.|$)")
    message(FATAL_ERROR
      "${what} '${src_dir}' holds LIGGGHTS version '${version}', but flexchain needs 3.8.x: "
      "its patches and styles are written against the 3.8 internals.")
  endif()
  set(LIGGGHTS_VERSION "${version}" PARENT_SCOPE)
endfunction()

function(flexchain_fetch_verified_tarball cache_dir out_tarball)
  set(tarball "${cache_dir}/${LIGGGHTS_TARBALL_NAME}")
  if(NOT EXISTS "${tarball}")
    message(STATUS "Fetching Debian's LIGGGHTS source package into ${cache_dir}")
    execute_process(
      COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/fetch-liggghts-source.sh" "${cache_dir}"
      RESULT_VARIABLE fetch_result)
    if(NOT fetch_result EQUAL 0 OR NOT EXISTS "${tarball}")
      message(FATAL_ERROR
        "Could not fetch ${LIGGGHTS_TARBALL_NAME} with apt-get source (see the messages above).\n"
        "Place a copy in ${cache_dir}, or configure with -DLIGGGHTS_SOURCE_DIR=<LIGGGHTS src/ tree>.")
    endif()
  endif()
  file(SHA256 "${tarball}" actual)
  if(NOT actual STREQUAL LIGGGHTS_TARBALL_SHA256)
    file(REMOVE "${tarball}")
    message(FATAL_ERROR
      "Checksum mismatch for ${tarball}: got SHA-256 ${actual}, expected ${LIGGGHTS_TARBALL_SHA256}.\n"
      "The file was removed. Configure again to download it anew.")
  endif()
  set(${out_tarball} "${tarball}" PARENT_SCOPE)
endfunction()

# Sets LIGGGHTS_PRISTINE_SRC (a src/ tree that is never modified) and LIGGGHTS_VERSION.
function(flexchain_pristine_source)
  if(LIGGGHTS_SOURCE_DIR)
    get_filename_component(src "${LIGGGHTS_SOURCE_DIR}" ABSOLUTE)
    flexchain_check_liggghts_tree("${src}" "LIGGGHTS_SOURCE_DIR")
  else()
    flexchain_fetch_verified_tarball("${FLEXCHAIN_CACHE_DIR}" tarball)
    set(unpack_dir "${CMAKE_BINARY_DIR}/_deps/liggghts-pristine")
    set(stamp "${unpack_dir}/.unpacked-${LIGGGHTS_TARBALL_SHA256}")
    if(NOT EXISTS "${stamp}")
      file(REMOVE_RECURSE "${unpack_dir}")
      file(ARCHIVE_EXTRACT INPUT "${tarball}" DESTINATION "${unpack_dir}")
      file(TOUCH "${stamp}")
    endif()
    file(GLOB top LIST_DIRECTORIES true "${unpack_dir}/LIGGGHTS-*")
    set(src "${top}/src")
    flexchain_check_liggghts_tree("${src}" "The unpacked ${LIGGGHTS_TARBALL_NAME}")
  endif()
  set(LIGGGHTS_PRISTINE_SRC "${src}" PARENT_SCOPE)
  set(LIGGGHTS_VERSION "${LIGGGHTS_VERSION}" PARENT_SCOPE)
endfunction()

# --- merged tree ------------------------------------------------------------------------------

# Files named in a patch's "+++ b/src/<file>" lines.
function(flexchain_patched_files patch out_files)
  file(STRINGS "${patch}" lines REGEX "^\\+\\+\\+ b/src/")
  set(files "")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "^\\+\\+\\+ b/src/([^ \t]+).*" "\\1" name "${line}")
    list(APPEND files "${name}")
  endforeach()
  set(${out_files} "${files}" PARENT_SCOPE)
endfunction()

# Copies pristine -> merged, applies the patches, adds the plugin files.
# Sets LIGGGHTS_MERGED_SRC.
function(flexchain_merge_tree pristine_src patches plugin_files)
  set(merged "${CMAKE_BINARY_DIR}/liggghts-src/src")
  set(stage "${CMAKE_BINARY_DIR}/_deps/patch-stage")
  file(MAKE_DIRECTORY "${merged}")

  set(patched "")
  foreach(patch IN LISTS patches)
    flexchain_patched_files("${patch}" files)
    list(APPEND patched ${files})
  endforeach()
  list(REMOVE_DUPLICATES patched)

  # Plugin files add styles; changing a stock file is the job of a patch in patches/.
  foreach(file IN LISTS plugin_files)
    get_filename_component(name "${file}" NAME)
    if(EXISTS "${pristine_src}/${name}")
      message(FATAL_ERROR
        "src_plugin/${name} has the name of a stock LIGGGHTS file. Plugin files may only add "
        "new files; change stock files with a patch in patches/.")
    endif()
  endforeach()

  # Stock files: file(COPY) keeps timestamps and skips files whose timestamp is unchanged.
  set(excludes "")
  foreach(name IN LISTS patched)
    list(APPEND excludes PATTERN "${name}" EXCLUDE)
  endforeach()
  file(COPY "${pristine_src}/" DESTINATION "${merged}"
       PATTERN "Obj_*" EXCLUDE PATTERN "style_*.h" EXCLUDE ${excludes})

  # Patched files: patch a fresh copy in a staging tree, then copy it in only if it changed.
  file(REMOVE_RECURSE "${stage}")
  foreach(name IN LISTS patched)
    file(COPY "${pristine_src}/${name}" DESTINATION "${stage}/src")
  endforeach()
  foreach(patch IN LISTS patches)
    execute_process(
      COMMAND patch --batch --forward --silent -p1 -i "${patch}"
      WORKING_DIRECTORY "${stage}"
      RESULT_VARIABLE patch_result OUTPUT_VARIABLE patch_output ERROR_VARIABLE patch_output)
    if(NOT patch_result EQUAL 0)
      message(FATAL_ERROR "Patch ${patch} does not apply to ${pristine_src}:\n${patch_output}")
    endif()
  endforeach()
  foreach(name IN LISTS patched)
    file(COPY_FILE "${stage}/src/${name}" "${merged}/${name}" ONLY_IF_DIFFERENT)
  endforeach()

  # Plugin files, and removal of those deleted from src_plugin since the last configure.
  set(manifest "${CMAKE_BINARY_DIR}/liggghts-src/plugin-files.txt")
  set(current "")
  foreach(file IN LISTS plugin_files)
    get_filename_component(name "${file}" NAME)
    file(COPY "${file}" DESTINATION "${merged}")
    list(APPEND current "${name}")
  endforeach()
  if(EXISTS "${manifest}")
    file(STRINGS "${manifest}" previous)
    foreach(name IN LISTS previous)
      if(NOT name IN_LIST current)
        file(REMOVE "${merged}/${name}")
      endif()
    endforeach()
  endif()
  list(JOIN current "\n" manifest_text)
  file(WRITE "${manifest}" "${manifest_text}\n")

  set(LIGGGHTS_MERGED_SRC "${merged}" PARENT_SCOPE)
endfunction()

# Runs LIGGGHTS's own generators, so that every *_model_*.h, bond_*.h, angle_*.h, fix_*.h, ...
# present in the merged tree is registered. Make.sh rewrites a style header only if it changed.
function(flexchain_generate_styles merged)
  # style_contact_model.whitelist caches Make.sh's automatic list of model combinations, which
  # takes it about 20 s to build. Rebuild it whenever the set of contact models changes, so that
  # a new *_model_*.h is picked up. Our own combinations come from the user whitelist.
  file(GLOB model_headers "${merged}/*_model_*.h")
  list(SORT model_headers)
  set(models "")
  foreach(header IN LISTS model_headers)
    file(STRINGS "${header}" lines REGEX "^(SURFACE|NORMAL|TANGENTIAL|COHESION|ROLLING)_MODEL\\(")
    list(APPEND models ${lines})
  endforeach()
  set(signature_file "${CMAKE_BINARY_DIR}/liggghts-src/contact-models.txt")
  set(previous "")
  if(EXISTS "${signature_file}")
    file(READ "${signature_file}" previous)
  endif()
  if(NOT previous STREQUAL "${models}")
    file(REMOVE "${merged}/style_contact_model.whitelist")
    file(WRITE "${signature_file}" "${models}")
  endif()
  foreach(what style models)
    execute_process(
      COMMAND sh Make.sh ${what}
      WORKING_DIRECTORY "${merged}"
      RESULT_VARIABLE result OUTPUT_VARIABLE output ERROR_VARIABLE output)
    if(NOT result EQUAL 0)
      message(FATAL_ERROR "'sh Make.sh ${what}' failed in ${merged}:\n${output}")
    endif()
  endforeach()
endfunction()
