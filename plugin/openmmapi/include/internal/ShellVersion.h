#ifndef OMM_CORESHELL_SHELLVERSION_H_
#define OMM_CORESHELL_SHELLVERSION_H_

// The OpenMM this plugin was compiled against.  OpenMM's libraries carry no versioned soname, so a
// plugin built for one OpenMM loads into another without an error (measured: built against 8.6.1,
// it loaded into 8.5.2); its classes would then disagree with OpenMM's on the layout of Force,
// Integrator and ContextImpl.  So the plugin registers nothing (kernels, XML proxies) unless the
// running OpenMM is the one it was built for: an OpenMM of another version then reads a system.xml
// of the package with its plain "no serialization proxy registered for type 'OmmCoreShellForce'",
// and omm_coreshell says at import what to install.

#include "openmm/Platform.h"
#include <string>

#ifndef SHELLFORCE_OPENMM_VERSION
#error "SHELLFORCE_OPENMM_VERSION (the OpenMM version compiled against) must be defined by the build"
#endif

namespace OmmCoreShell {

inline bool builtForThisOpenMM() { return OpenMM::Platform::getOpenMMVersion() == std::string(SHELLFORCE_OPENMM_VERSION); }

} // namespace OmmCoreShell

#endif
